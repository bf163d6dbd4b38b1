//! Library enums as command-line values, by the library's own names: the list of names is read
//! from the type's OpenAPI schema (the `enum` of its serde names) and a name becomes a value by
//! serde, so the command line keeps no list of its own.

use std::any::TypeId;
use std::collections::HashMap;
use std::ffi::OsStr;
use std::fmt;
use std::marker::PhantomData;
use std::sync::{Mutex, OnceLock};

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::error::ErrorKind;
use serde::Serialize;
use serde::de::DeserializeOwned;
use utoipa::ToSchema;
use utoipa::openapi::schema::Schema;
use utoipa::openapi::{OneOf, RefOr};

/// A library enum value, shown by its serde name (so clap can print it as a default).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Named<T>(pub T);

impl<T: Serialize> fmt::Display for Named<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match serde_json::to_value(&self.0) {
            Ok(serde_json::Value::String(s)) => f.write_str(&s),
            _ => Err(fmt::Error),
        }
    }
}

/// The clap value parser of a library enum `T`.
pub struct NamedParser<T>(PhantomData<fn() -> T>);

impl<T> NamedParser<T> {
    pub fn new() -> Self {
        Self(PhantomData)
    }
}

impl<T> Clone for NamedParser<T> {
    fn clone(&self) -> Self {
        Self::new()
    }
}

/// The serde names of `T`'s variants, from its schema; computed once per type (clap takes
/// `'static` names).
fn names<T: ToSchema + 'static>() -> &'static [&'static str] {
    static CACHE: OnceLock<Mutex<HashMap<TypeId, &'static [&'static str]>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| Mutex::new(HashMap::new()));
    let mut map = match cache.lock() {
        Ok(m) => m,
        Err(poisoned) => poisoned.into_inner(),
    };
    map.entry(TypeId::of::<T>()).or_insert_with(|| {
        let mut out = Vec::new();
        collect_names(&T::schema(), &mut out);
        let leaked: Vec<&'static str> = out
            .into_iter()
            .map(|s| &*Box::leak(s.into_boxed_str()))
            .collect();
        Box::leak(leaked.into_boxed_slice())
    })
}

/// The string values of a schema's `enum`, also through `oneOf` (variants with descriptions).
fn collect_names(schema: &RefOr<Schema>, out: &mut Vec<String>) {
    match schema {
        RefOr::T(Schema::Object(o)) => {
            for v in o.enum_values.iter().flatten() {
                if let Some(s) = v.as_str() {
                    out.push(s.to_string());
                }
            }
        }
        RefOr::T(Schema::OneOf(OneOf { items, .. })) => {
            for item in items {
                collect_names(item, out);
            }
        }
        _ => {}
    }
}

impl<T> TypedValueParser for NamedParser<T>
where
    T: ToSchema + DeserializeOwned + Clone + Send + Sync + 'static,
{
    type Value = Named<T>;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<Self::Value, clap::Error> {
        let names = names::<T>();
        // clap's own check (and its error listing the names), honouring `ignore_case`.
        let given = PossibleValuesParser::new(names.iter().copied()).parse_ref(cmd, arg, value)?;
        let ignore_case = arg.is_some_and(clap::Arg::is_ignore_case_set);
        let name = names
            .iter()
            .find(|n| {
                if ignore_case {
                    n.eq_ignore_ascii_case(&given)
                } else {
                    **n == given
                }
            })
            .copied()
            .unwrap_or(given.as_str());
        serde_json::from_value(serde_json::Value::String(name.to_string()))
            .map(Named)
            .map_err(|e| clap::Error::raw(ErrorKind::InvalidValue, format!("{name}: {e}\n")))
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        Some(Box::new(
            names::<T>().iter().map(|n| PossibleValue::new(*n)),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use railwim::wim::calibration::CalibrationMethod;
    use railwim::wim::estimate::{Estimator, LineCategory};

    #[test]
    fn the_names_are_the_serde_names_of_every_variant() {
        assert_eq!(names::<CalibrationMethod>(), ["moving-mass", "vehicle"]);
        assert_eq!(names::<Estimator>(), ["coherent", "paper-eq7"]);
        assert_eq!(names::<LineCategory>(), ["A", "B", "C", "D", "E"]);
        assert_eq!(Named(Estimator::PaperEq7).to_string(), "paper-eq7");
    }
}
