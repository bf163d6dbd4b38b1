//! The name serde gives an enum's unit variant: the one spelling of a name that JSON, the OpenAPI
//! document, a record's tags and an enum's `as_str` share. An enum derives `Serialize` with its
//! `rename_all` (or a variant's `rename`), and its `as_str` reads the name back from serde here
//! instead of spelling it a second time.

use std::fmt;

use serde::Serialize;
use serde::ser::{self, Impossible};

/// The name `value` serialises to, for a unit variant of an enum deriving `Serialize`.
///
/// # Panics
/// If `value` does not serialise as a unit variant: a programming error (an `as_str` of an enum
/// with data), which every such enum's unit test would show.
pub fn variant_name<T: Serialize + ?Sized>(value: &T) -> &'static str {
    match value.serialize(VariantName) {
        Ok(name) => name,
        Err(NotAUnitVariant) => panic!("variant_name: the value is not a unit variant of an enum"),
    }
}

/// A serializer that accepts a unit variant only, and answers its name.
struct VariantName;

/// What [`VariantName`] answers for anything but a unit variant.
#[derive(Debug)]
struct NotAUnitVariant;

impl fmt::Display for NotAUnitVariant {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("not a unit variant")
    }
}

impl std::error::Error for NotAUnitVariant {}

impl ser::Error for NotAUnitVariant {
    fn custom<M: fmt::Display>(_: M) -> Self {
        Self
    }
}

type Refused = Impossible<&'static str, NotAUnitVariant>;

impl ser::Serializer for VariantName {
    type Ok = &'static str;
    type Error = NotAUnitVariant;
    type SerializeSeq = Refused;
    type SerializeTuple = Refused;
    type SerializeTupleStruct = Refused;
    type SerializeTupleVariant = Refused;
    type SerializeMap = Refused;
    type SerializeStruct = Refused;
    type SerializeStructVariant = Refused;

    fn serialize_unit_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
    ) -> Result<&'static str, NotAUnitVariant> {
        Ok(variant)
    }

    fn serialize_bool(self, _: bool) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_i8(self, _: i8) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_i16(self, _: i16) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_i32(self, _: i32) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_i64(self, _: i64) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_u8(self, _: u8) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_u16(self, _: u16) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_u32(self, _: u32) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_u64(self, _: u64) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_f32(self, _: f32) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_f64(self, _: f64) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_char(self, _: char) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_str(self, _: &str) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_bytes(self, _: &[u8]) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_none(self) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_some<T: Serialize + ?Sized>(self, _: &T) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_unit(self) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: &T,
    ) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<&'static str, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Refused, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_tuple(self, _: usize) -> Result<Refused, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Refused, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Refused, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Refused, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Refused, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Refused, NotAUnitVariant> {
        Err(NotAUnitVariant)
    }
}

/// Unit-test helpers (this crate's and the crates above it) for an enum whose names are serde's:
/// every variant's `as_str` is its JSON and reads back as itself, and under the `clap` feature
/// its command-line name is the same. They panic on a mismatch, as a test's asserts do.
#[doc(hidden)]
pub mod testing {
    use super::variant_name;
    use serde::Serialize;
    use serde::de::DeserializeOwned;
    use std::fmt::Debug;

    /// Each of `values`: `as_str` is the JSON string serde writes, which deserialises to it.
    pub fn round_trips<T>(values: &[T], as_str: fn(T) -> &'static str)
    where
        T: Serialize + DeserializeOwned + PartialEq + Debug + Copy,
    {
        for &v in values {
            let name = as_str(v);
            assert_eq!(name, variant_name(&v));
            assert_eq!(
                serde_json::to_value(v).ok(),
                Some(serde_json::Value::from(name))
            );
            let back: Option<T> = serde_json::from_value(serde_json::Value::from(name)).ok();
            assert_eq!(back, Some(v), "{name:?} reads back as another value");
        }
    }

    /// Every variant's clap name (`--option NAME`) is its serde name.
    #[cfg(feature = "clap")]
    pub fn clap_names_are_serde_names<T: clap::ValueEnum + Serialize>() {
        for v in T::value_variants() {
            let clap_name = v.to_possible_value().map(|p| p.get_name().to_string());
            assert_eq!(clap_name.as_deref(), Some(variant_name(v)));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::testing::round_trips;
    use super::*;
    use crate::rails::Rail;
    use crate::site::Rails;
    use crate::train::Direction;

    #[derive(Serialize)]
    #[serde(rename_all = "kebab-case")]
    enum Named {
        OneWord,
        #[serde(rename = "din+")]
        Renamed,
        #[allow(dead_code)]
        WithData(u8),
    }

    #[test]
    fn a_unit_variant_is_named_as_serde_writes_it() {
        assert_eq!(variant_name(&Named::OneWord), "one-word");
        assert_eq!(variant_name(&Named::Renamed), "din+");
    }

    #[test]
    #[should_panic(expected = "not a unit variant")]
    fn a_variant_with_data_has_no_name() {
        variant_name(&Named::WithData(1));
    }

    #[test]
    fn the_models_enums_are_named_by_serde_alone() {
        round_trips(&Rail::BOTH, Rail::as_str);
        round_trips(&[Rails::Lumped, Rails::Both], Rails::as_str);
        round_trips(&[Direction::Up, Direction::Down], Direction::as_str);
    }

    #[cfg(feature = "clap")]
    #[test]
    fn the_models_clap_names_are_serde_names() {
        use super::testing::clap_names_are_serde_names;
        clap_names_are_serde_names::<Rail>();
        clap_names_are_serde_names::<Rails>();
        clap_names_are_serde_names::<Direction>();
    }
}
