//! Planar multibody vehicles (docs/model.md §2, paper §3.2 and Table 2; Zhai & Cai).
//!
//! A vehicle is a set of rigid bodies (bounce, and pitch where a pitch inertia is given), one
//! wheelset per axle (bounce only, its unsprung mass), and vertical spring–dashpot suspensions
//! between them. All forces are vertical. The dynamic stiffness is K_v(Ω) = K − Ω²M + iΩC and the
//! receptance at the wheels A_v = Bᵀ K_v⁻¹ B, where B puts a unit downward force on each wheelset.
//! Positions are longitudinal, measured from the leading axle (positive forward, so trailing axles
//! have negative positions).
//!
//! The same definition, with its roll data, gives the antisymmetric model of the two-rail model
//! (docs/model.md §9 "Vehicles in roll"): one roll DOF per body and per wheelset, the suspensions
//! acting in pairs at a lateral semi-spacing. [`Vehicle::roll_model`] writes it in per-axle form
//! (the wheel's y = b₀·φ, the force D = F_L − F_R), which is the bounce-only model of an
//! equivalent definition, and assembles it with the same code.

use num_complex::Complex64 as C;
use serde::{Deserialize, Serialize};

use super::contact::WHEEL_CONTACT_SEMI_SPACING_M;
use super::flat::{DEFAULT_WHEEL_RADIUS_M, FlatInput, MAX_WHEEL_RADIUS_M, MIN_WHEEL_RADIUS_M};
use super::linalg::CMatrix;
use super::{InvalidInput, require_finite, require_non_negative, require_positive};

/// A rigid body of the vehicle (car body, bogie).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Body {
    #[cfg_attr(feature = "schema", schema(example = "car"))]
    pub name: String,
    #[cfg_attr(feature = "schema", schema(example = 35640.0))]
    pub mass_kg: f64,
    /// Pitch moment of inertia; omitted or null for a body that only bounces.
    #[serde(default)]
    #[cfg_attr(feature = "schema", schema(example = 1475000.0, nullable))]
    pub pitch_inertia_kg_m2: Option<f64>,
    /// Position of the centre of mass from the leading axle (m).
    #[cfg_attr(feature = "schema", schema(example = -10.85))]
    pub x_m: f64,
    /// Roll moment of inertia about the body's longitudinal axis (kg m²): what a two-rail run
    /// needs (docs/model.md §9 "Vehicles in roll"); omitted for a one-rail run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 75000.0, nullable))]
    pub roll_inertia_kg_m2: Option<f64>,
}

/// What the lower end of a suspension is attached to.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Attachment {
    /// A body, by name.
    Body(String),
    /// A wheelset, by axle index (0 = leading).
    Axle(usize),
}

/// A vertical spring–dashpot between a body and a body or wheelset.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Suspension {
    /// The body above, by name.
    #[cfg_attr(feature = "schema", schema(example = "car"))]
    pub upper: String,
    pub lower: Attachment,
    /// Where it acts, from the leading axle (m).
    #[cfg_attr(feature = "schema", schema(example = -1.35))]
    pub x_m: f64,
    #[cfg_attr(feature = "schema", schema(example = 734832.0))]
    pub stiffness_n_per_m: f64,
    #[cfg_attr(feature = "schema", schema(example = 35000.0))]
    pub damping_ns_per_m: f64,
    /// Lateral semi-spacing b_s of the pair of springs and dampers this suspension stands for
    /// (m, from the track centre line): its roll stiffness is k·b_s². What a two-rail run needs
    /// (docs/model.md §9 "Vehicles in roll"); omitted for a one-rail run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 1.0, nullable))]
    pub lateral_semi_spacing_m: Option<f64>,
}

/// One axle (wheelset) of the vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct Axle {
    /// Position from the leading axle (m): 0 for the first, negative behind it.
    #[cfg_attr(feature = "schema", schema(example = 0.0))]
    pub x_m: f64,
    /// Unsprung mass of the wheelset M_r (kg).
    #[cfg_attr(feature = "schema", schema(example = 1711.0))]
    pub unsprung_mass_kg: f64,
    /// Static axle load Q (N), both wheels together.
    #[cfg_attr(feature = "schema", schema(example = 130000.0))]
    pub static_load_n: f64,
    /// Roll moment of inertia of the wheelset about its centre (kg m²): what a two-rail run
    /// needs (docs/model.md §9 "Vehicles in roll"); omitted for a one-rail run.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 1050.0, nullable))]
    pub roll_inertia_kg_m2: Option<f64>,
}

/// A vehicle in the form of docs/model.md §2: bodies, suspensions, axles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[serde(deny_unknown_fields)]
pub struct VehicleDef {
    #[cfg_attr(feature = "schema", schema(example = "my-wagon"))]
    pub name: String,
    #[serde(default)]
    pub bodies: Vec<Body>,
    #[serde(default)]
    pub suspensions: Vec<Suspension>,
    #[cfg_attr(feature = "schema", schema(min_items = 1, max_items = 32))]
    pub axles: Vec<Axle>,
    /// Length over buffers (m): what a vehicle's mass per metre (EN 15528's classes 1–6) is
    /// taken over. Optional; at least the axle span and at most 100 m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 26.9, nullable))]
    pub length_over_buffers_m: Option<f64>,
    /// The wheels' rolling radius (m), 0.2 to 0.7: where a wheel flat strikes (every 2πR) and
    /// how deep it is (docs/model.md §12) [default 0.46, a 0.92 m wheel].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[cfg_attr(feature = "schema", schema(example = 0.46, nullable))]
    pub wheel_radius_m: Option<f64>,
}

/// The longest vehicle a definition may claim (m): the longest rail vehicles built are about
/// 40 m over buffers (articulated units are several vehicles).
pub const MAX_LENGTH_OVER_BUFFERS_M: f64 = 100.0;

/// The largest roll inertia a body may claim (kg m²): a 300 t body with a 3 m radius of gyration
/// about its roll axis has 2.7e6; a value above 1e7 is a unit slip (g m², kg cm²), not a vehicle.
pub const MAX_BODY_ROLL_INERTIA_KG_M2: f64 = 1.0e7;
/// The largest roll inertia a wheelset may claim (kg m²): a heavy 3 t wheelset with all its mass
/// at the wheels (0.75 m out) has about 1.7e3.
pub const MAX_WHEELSET_ROLL_INERTIA_KG_M2: f64 = 1.0e5;
/// The widest lateral semi-spacing of a suspension (m): the widest loading gauges are under 4 m
/// wide, so no spring sits more than 2 m from the track centre line.
pub const MAX_LATERAL_SEMI_SPACING_M: f64 = 2.0;

/// The names of the built-in vehicles.
pub const PRESETS: [&str; 3] = ["alfa-pendular", "freight-wagon", "moving-mass"];

/// The moving mass of the paper's calibration (§5.2): M_s = 2003 kg, Q = 195 kN.
pub const MOVING_MASS_KG: f64 = 2003.0;
pub const MOVING_MASS_LOAD_N: f64 = 195_000.0;

impl VehicleDef {
    /// A built-in vehicle by name (docs/model.md §2 table), or `None`.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "alfa-pendular" => Some(alfa_pendular()),
            "freight-wagon" => Some(freight_wagon()),
            "moving-mass" => Some(moving_mass(MOVING_MASS_KG, MOVING_MASS_LOAD_N)),
            _ => None,
        }
    }

    pub fn axle_positions(&self) -> Vec<f64> {
        self.axles.iter().map(|a| a.x_m).collect()
    }

    pub fn unsprung_masses(&self) -> Vec<f64> {
        self.axles.iter().map(|a| a.unsprung_mass_kg).collect()
    }

    pub fn static_loads(&self) -> Vec<f64> {
        self.axles.iter().map(|a| a.static_load_n).collect()
    }

    /// The same vehicle with other static axle loads (one per axle).
    pub fn with_axle_loads(mut self, loads: &[f64]) -> Result<Self, InvalidInput> {
        if loads.len() != self.axles.len() {
            return Err(InvalidInput::new(
                "axle_loads_n",
                format!(
                    "needs one load per axle: {} axles, {} loads",
                    self.axles.len(),
                    loads.len()
                ),
            ));
        }
        for (i, (a, &q)) in self.axles.iter_mut().zip(loads).enumerate() {
            a.static_load_n = require_positive(&format!("axle_loads_n[{i}]"), q)?;
        }
        Ok(self)
    }

    /// Checks the definition: finite, positive masses and stiffnesses, names that resolve, axles
    /// ordered from the leading one (x = 0) backwards, every wheelset held by a suspension unless
    /// the vehicle is a lone moving mass.
    pub fn validate(&self) -> Result<(), InvalidInput> {
        if self.name.trim().is_empty() || self.name.len() > 100 {
            return Err(InvalidInput::new("name", "must be 1 to 100 characters"));
        }
        if self.axles.is_empty() || self.axles.len() > 32 {
            return Err(InvalidInput::new("axles", "must list 1 to 32 axles"));
        }
        if self.bodies.len() > 32 || self.suspensions.len() > 128 {
            return Err(InvalidInput::new(
                "bodies",
                "at most 32 bodies and 128 suspensions",
            ));
        }
        self.check_axles()?;
        self.check_length()?;
        self.check_bodies()?;
        for (i, s) in self.suspensions.iter().enumerate() {
            self.check_suspension(&format!("suspensions[{i}]"), s)?;
        }
        self.check_wheelsets_held()
    }

    /// Each axle's numbers, the leading one at 0 and the others behind it in order.
    fn check_axles(&self) -> Result<(), InvalidInput> {
        for (i, a) in self.axles.iter().enumerate() {
            let f = format!("axles[{i}]");
            require_finite(&format!("{f}.x_m"), a.x_m)?;
            require_positive(&format!("{f}.unsprung_mass_kg"), a.unsprung_mass_kg)?;
            require_positive(&format!("{f}.static_load_n"), a.static_load_n)?;
            if let Some(j) = a.roll_inertia_kg_m2 {
                require_at_most(
                    &format!("{f}.roll_inertia_kg_m2"),
                    j,
                    MAX_WHEELSET_ROLL_INERTIA_KG_M2,
                    "kg m²",
                )?;
            }
        }
        if self.axles[0].x_m != 0.0 {
            return Err(InvalidInput::new(
                "axles[0].x_m",
                "the leading axle is at 0",
            ));
        }
        for i in 1..self.axles.len() {
            if self.axles[i].x_m >= self.axles[i - 1].x_m {
                return Err(InvalidInput::new(
                    format!("axles[{i}].x_m"),
                    "axles run from the leading one backwards: each x_m below the one before",
                ));
            }
        }
        Ok(())
    }

    /// The wheel radius a flat rolls on (m): the one given, else [`DEFAULT_WHEEL_RADIUS_M`].
    pub fn wheel_radius(&self) -> f64 {
        self.wheel_radius_m.unwrap_or(DEFAULT_WHEEL_RADIUS_M)
    }

    /// The length over buffers, if given: at least the axle span; the wheel radius, if given.
    fn check_length(&self) -> Result<(), InvalidInput> {
        if let Some(r) = self.wheel_radius_m
            && !(r.is_finite() && (MIN_WHEEL_RADIUS_M..=MAX_WHEEL_RADIUS_M).contains(&r))
        {
            return Err(InvalidInput::new(
                "wheel_radius_m",
                format!("must be {MIN_WHEEL_RADIUS_M} to {MAX_WHEEL_RADIUS_M} m (got {r})"),
            ));
        }
        if let Some(l) = self.length_over_buffers_m {
            let span = -self.axles[self.axles.len() - 1].x_m;
            if !l.is_finite() || l < span || l > MAX_LENGTH_OVER_BUFFERS_M {
                return Err(InvalidInput::new(
                    "length_over_buffers_m",
                    format!(
                        "must be a finite length of at least the axle span ({span} m) and at most {MAX_LENGTH_OVER_BUFFERS_M} m (got {l})"
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Each body's numbers, and its name unique.
    fn check_bodies(&self) -> Result<(), InvalidInput> {
        for (i, b) in self.bodies.iter().enumerate() {
            let f = format!("bodies[{i}]");
            require_positive(&format!("{f}.mass_kg"), b.mass_kg)?;
            require_finite(&format!("{f}.x_m"), b.x_m)?;
            if let Some(j) = b.pitch_inertia_kg_m2 {
                require_positive(&format!("{f}.pitch_inertia_kg_m2"), j)?;
            }
            if let Some(j) = b.roll_inertia_kg_m2 {
                require_at_most(
                    &format!("{f}.roll_inertia_kg_m2"),
                    j,
                    MAX_BODY_ROLL_INERTIA_KG_M2,
                    "kg m²",
                )?;
            }
            if self.bodies[..i].iter().any(|o| o.name == b.name) {
                return Err(InvalidInput::new(
                    format!("{f}.name"),
                    "body names must be unique",
                ));
            }
        }
        Ok(())
    }

    /// Suspension `s` (field `f`): what it joins exists, and its numbers.
    fn check_suspension(&self, f: &str, s: &Suspension) -> Result<(), InvalidInput> {
        if self.body_index(&s.upper).is_none() {
            return Err(InvalidInput::new(
                format!("{f}.upper"),
                format!("no body named '{}'", s.upper),
            ));
        }
        match &s.lower {
            Attachment::Body(name) => {
                if self.body_index(name).is_none() || *name == s.upper {
                    return Err(InvalidInput::new(
                        format!("{f}.lower.body"),
                        format!("must name another body (got '{name}')"),
                    ));
                }
            }
            Attachment::Axle(j) => {
                if *j >= self.axles.len() {
                    return Err(InvalidInput::new(format!("{f}.lower.axle"), "no such axle"));
                }
            }
        }
        require_finite(&format!("{f}.x_m"), s.x_m)?;
        require_positive(&format!("{f}.stiffness_n_per_m"), s.stiffness_n_per_m)?;
        require_non_negative(&format!("{f}.damping_ns_per_m"), s.damping_ns_per_m)?;
        if let Some(b) = s.lateral_semi_spacing_m {
            require_at_most(
                &format!("{f}.lateral_semi_spacing_m"),
                b,
                MAX_LATERAL_SEMI_SPACING_M,
                "m",
            )?;
        }
        Ok(())
    }

    /// A vehicle with bodies holds every wheelset by a suspension (a lone moving mass has none).
    fn check_wheelsets_held(&self) -> Result<(), InvalidInput> {
        if !self.bodies.is_empty() {
            for j in 0..self.axles.len() {
                if !self
                    .suspensions
                    .iter()
                    .any(|s| s.lower == Attachment::Axle(j))
                {
                    return Err(InvalidInput::new(
                        format!("axles[{j}]"),
                        "no suspension holds this wheelset",
                    ));
                }
            }
        }
        Ok(())
    }

    fn body_index(&self, name: &str) -> Option<usize> {
        self.bodies.iter().position(|b| b.name == name)
    }

    /// The definition checked once, as the model and the method take it.
    pub fn check(self) -> Result<Vehicle, InvalidInput> {
        self.validate()?;
        Ok(Vehicle(self))
    }

    /// The bounce-only definition whose model is this one's in roll, in per-axle form
    /// (docs/model.md §9 "Vehicles in roll"): with b₀ the contact semi-spacing, a body or wheelset
    /// of roll inertia I_x becomes a mass I_x/b₀² (its DOF y = b₀·φ, the wheel's displacement on
    /// the left rail), a suspension pair at semi-spacing b_s a spring k·(b_s/b₀)² and a damper
    /// c·(b_s/b₀)² (roll stiffness k·b_s², moment b₀·D). Pitch is dropped (it is symmetric).
    /// Refuses a definition that lacks a roll datum, naming the first one (bodies, then axles,
    /// then suspensions).
    fn roll_equivalent(&self) -> Result<VehicleDef, InvalidInput> {
        const NEEDED: &str = "a two-rail run needs it (docs/model.md §9 \"Vehicles in roll\"): \
                              give every body and axle a roll_inertia_kg_m2 and every suspension a \
                              lateral_semi_spacing_m";
        let b0_sq = WHEEL_CONTACT_SEMI_SPACING_M * WHEEL_CONTACT_SEMI_SPACING_M;
        let bodies = self
            .bodies
            .iter()
            .enumerate()
            .map(|(i, b)| {
                let j = b.roll_inertia_kg_m2.ok_or_else(|| {
                    InvalidInput::new(format!("vehicle.bodies[{i}].roll_inertia_kg_m2"), NEEDED)
                })?;
                Ok(Body {
                    mass_kg: j / b0_sq,
                    pitch_inertia_kg_m2: None,
                    roll_inertia_kg_m2: None,
                    ..b.clone()
                })
            })
            .collect::<Result<Vec<_>, InvalidInput>>()?;
        let axles = self
            .axles
            .iter()
            .enumerate()
            .map(|(i, a)| {
                let j = a.roll_inertia_kg_m2.ok_or_else(|| {
                    InvalidInput::new(format!("vehicle.axles[{i}].roll_inertia_kg_m2"), NEEDED)
                })?;
                Ok(Axle {
                    unsprung_mass_kg: j / b0_sq,
                    roll_inertia_kg_m2: None,
                    ..a.clone()
                })
            })
            .collect::<Result<Vec<_>, InvalidInput>>()?;
        let suspensions = self
            .suspensions
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let b = s.lateral_semi_spacing_m.ok_or_else(|| {
                    InvalidInput::new(
                        format!("vehicle.suspensions[{i}].lateral_semi_spacing_m"),
                        NEEDED,
                    )
                })?;
                let arm = b * b / b0_sq;
                Ok(Suspension {
                    stiffness_n_per_m: s.stiffness_n_per_m * arm,
                    damping_ns_per_m: s.damping_ns_per_m * arm,
                    lateral_semi_spacing_m: None,
                    ..s.clone()
                })
            })
            .collect::<Result<Vec<_>, InvalidInput>>()?;
        Ok(VehicleDef {
            name: self.name.clone(),
            bodies,
            suspensions,
            axles,
            length_over_buffers_m: self.length_over_buffers_m,
            wheel_radius_m: self.wheel_radius_m,
        })
    }

    /// Assembles the multibody model of a checked definition (see [`Vehicle::model`]).
    fn assemble(&self) -> VehicleModel {
        // DOF numbering: each body's bounce (and pitch), then each wheelset's bounce.
        let mut body_dofs = Vec::with_capacity(self.bodies.len());
        let mut mass = Vec::new();
        for b in &self.bodies {
            let z = mass.len();
            mass.push(b.mass_kg);
            let pitch = b.pitch_inertia_kg_m2.map(|j| {
                mass.push(j);
                z + 1
            });
            body_dofs.push((z, pitch, b.x_m));
        }
        let axle_dof: Vec<usize> = (0..self.axles.len()).map(|j| mass.len() + j).collect();
        mass.extend(self.axles.iter().map(|a| a.unsprung_mass_kg));
        let n = mass.len();
        let mut stiffness = vec![0.0; n * n];
        let mut damping = vec![0.0; n * n];
        // Relative displacement δ = z_upper(x) − z_lower(x) = L·q, with z_body(x) = z + (x − x_b)θ;
        // a suspension adds k LᵀL and c LᵀL.
        for s in &self.suspensions {
            let mut l = vec![0.0; n];
            let ub = self.body_index(&s.upper).unwrap_or(0);
            let (z, p, xb) = body_dofs[ub];
            l[z] += 1.0;
            if let Some(p) = p {
                l[p] += s.x_m - xb;
            }
            match &s.lower {
                Attachment::Body(name) => {
                    let (z, p, xb) = body_dofs[self.body_index(name).unwrap_or(0)];
                    l[z] -= 1.0;
                    if let Some(p) = p {
                        l[p] -= s.x_m - xb;
                    }
                }
                Attachment::Axle(j) => l[axle_dof[*j]] -= 1.0,
            }
            for i in 0..n {
                for j in 0..n {
                    stiffness[i * n + j] += s.stiffness_n_per_m * l[i] * l[j];
                    damping[i * n + j] += s.damping_ns_per_m * l[i] * l[j];
                }
            }
        }
        VehicleModel {
            mass,
            stiffness,
            damping,
            axle_dof,
        }
    }
}

/// A vehicle definition that has passed [`VehicleDef::validate`]: what the model and the method
/// take, so that a vehicle is checked once, where it enters (a preset, a file, a request body, a
/// stored catalogue entry), and never again on the way down.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "VehicleDef", into = "VehicleDef")]
pub struct Vehicle(VehicleDef);

impl Vehicle {
    /// A built-in vehicle by name (docs/model.md §2 table), or `None`.
    pub fn preset(name: &str) -> Option<Self> {
        // The presets are valid by construction (a unit test checks every one).
        VehicleDef::preset(name).map(Self)
    }

    /// The paper's moving mass of `mass_kg` carrying `load_n` (docs/model.md §2).
    pub fn moving_mass(mass_kg: f64, load_n: f64) -> Result<Self, InvalidInput> {
        moving_mass(mass_kg, load_n).check()
    }

    pub fn def(&self) -> &VehicleDef {
        &self.0
    }

    /// The same vehicle with other static axle loads (one per axle, each > 0).
    pub fn with_axle_loads(&self, loads: &[f64]) -> Result<Self, InvalidInput> {
        // Only the loads change, and `with_axle_loads` checks them as `validate` would.
        self.0.clone().with_axle_loads(loads).map(Self)
    }

    /// The assembled multibody model.
    pub fn model(&self) -> VehicleModel {
        self.0.assemble()
    }

    /// The antisymmetric (roll) model of the two-rail model in per-axle form (docs/model.md §9
    /// "Vehicles in roll"): one roll DOF per body, then one per wheelset (`axle_dof` numbered as
    /// in [`Vehicle::model`]), so that `receptance(Ω)` is the wheel's y = b₀·φ per unit
    /// D = F_L − F_R. Refuses a vehicle without roll data, naming the first missing field.
    pub fn roll_model(&self) -> Result<VehicleModel, InvalidInput> {
        Ok(self.0.roll_equivalent()?.assemble())
    }

    /// Whether every body and axle has a roll inertia and every suspension a lateral
    /// semi-spacing: whether [`Vehicle::roll_model`] exists.
    pub fn has_roll_data(&self) -> bool {
        self.0.roll_equivalent().is_ok()
    }

    /// The running gears (docs/model.md §8 "Derived quantities"), each as its axle indices,
    /// ordered by their first axle: a bogie is the axles whose suspension's upper body itself
    /// hangs below another body (the car body); an axle held straight by a body that hangs below
    /// nothing (a two-axle wagon's car body), or by no suspension at all (a moving mass), is its
    /// own running gear.
    pub fn running_gears(&self) -> Vec<Vec<usize>> {
        let d = &self.0;
        let hangs_below = |body: &str| {
            d.suspensions
                .iter()
                .any(|s| s.lower == Attachment::Body(body.to_string()))
        };
        let mut gears: Vec<(Option<&str>, Vec<usize>)> = Vec::new();
        for j in 0..d.axles.len() {
            let bogie = d
                .suspensions
                .iter()
                .find(|s| s.lower == Attachment::Axle(j))
                .map(|s| s.upper.as_str())
                .filter(|u| hangs_below(u));
            match bogie.and_then(|b| gears.iter_mut().find(|(g, _)| *g == Some(b))) {
                Some((_, axles)) => axles.push(j),
                None => gears.push((bogie, vec![j])),
            }
        }
        gears.into_iter().map(|(_, axles)| axles).collect()
    }
}

impl std::ops::Deref for Vehicle {
    type Target = VehicleDef;

    fn deref(&self) -> &VehicleDef {
        &self.0
    }
}

impl TryFrom<VehicleDef> for Vehicle {
    type Error = InvalidInput;

    fn try_from(def: VehicleDef) -> Result<Self, InvalidInput> {
        def.check()
    }
}

impl From<Vehicle> for VehicleDef {
    fn from(v: Vehicle) -> VehicleDef {
        v.0
    }
}

/// The assembled multibody model: diagonal mass, stiffness and damping matrices (row-major).
#[derive(Debug, Clone)]
pub struct VehicleModel {
    pub mass: Vec<f64>,
    pub stiffness: Vec<f64>,
    pub damping: Vec<f64>,
    /// The DOF of each axle's wheelset.
    pub axle_dof: Vec<usize>,
}

impl VehicleModel {
    pub fn dofs(&self) -> usize {
        self.mass.len()
    }

    /// K_v(Ω) = K − Ω²M + iΩC.
    pub fn dynamic_stiffness(&self, omega: f64) -> CMatrix {
        let n = self.dofs();
        let mut m = CMatrix::zeros(n);
        for i in 0..n {
            for j in 0..n {
                m.set(
                    i,
                    j,
                    C::new(self.stiffness[i * n + j], omega * self.damping[i * n + j]),
                );
            }
            m.add(i, i, C::new(-omega * omega * self.mass[i], 0.0));
        }
        m
    }

    /// A_v(Ω) = Bᵀ K_v⁻¹ B: displacement of wheelset i per unit downward force on wheelset j
    /// (row-major, axles × axles). `None` at a frequency where K_v is singular (Ω = 0 for a free
    /// vehicle: its rigid-body modes).
    pub fn receptance(&self, omega: f64) -> Option<CMatrix> {
        let na = self.axle_dof.len();
        let kv = self.dynamic_stiffness(omega);
        let cols = kv.inverse_columns(&self.axle_dof)?;
        let mut a = CMatrix::zeros(na);
        for (j, col) in cols.iter().enumerate() {
            for (i, &d) in self.axle_dof.iter().enumerate() {
                a.set(i, j, col[d]);
            }
        }
        Some(a)
    }
}

/// Checks that a user-supplied number is finite, > 0 and at most `max` (in `unit`).
fn require_at_most(field: &str, value: f64, max: f64, unit: &str) -> Result<f64, InvalidInput> {
    require_positive(field, value)?;
    if value > max {
        return Err(InvalidInput::new(
            field,
            format!("must be at most {max} {unit} (got {value})"),
        ));
    }
    Ok(value)
}

fn alfa_pendular() -> VehicleDef {
    // docs/model.md §2: a1 = 19 m between bogie centres, a2 = 2.7 m bogie wheelbase; Table 2's
    // suspension stiffnesses read in N/m. Roll data (assumed, docs/model.md §9): I_x = 75,000
    // (car), 2,100 (bogie), 1,050 (wheelset) kg m², every suspension pair at b_s = 1.0 m.
    let (k1, c1, k2, c2) = (1_652_820.0, 16_739.0, 734_832.0, 35_000.0);
    let (b1, b2) = (1.0, 1.0);
    let bogie = |name: &str, x: f64| Body {
        name: name.into(),
        mass_kg: 2829.0,
        pitch_inertia_kg_m2: Some(1931.49),
        x_m: x,
        roll_inertia_kg_m2: Some(2100.0),
    };
    let axle_x = [0.0, -2.7, -19.0, -21.7];
    let mut suspensions = vec![
        Suspension {
            upper: "car".into(),
            lower: Attachment::Body("bogie-1".into()),
            x_m: -1.35,
            stiffness_n_per_m: k2,
            damping_ns_per_m: c2,
            lateral_semi_spacing_m: Some(b2),
        },
        Suspension {
            upper: "car".into(),
            lower: Attachment::Body("bogie-2".into()),
            x_m: -20.35,
            stiffness_n_per_m: k2,
            damping_ns_per_m: c2,
            lateral_semi_spacing_m: Some(b2),
        },
    ];
    for (j, &x) in axle_x.iter().enumerate() {
        suspensions.push(Suspension {
            upper: if j < 2 { "bogie-1" } else { "bogie-2" }.into(),
            lower: Attachment::Axle(j),
            x_m: x,
            stiffness_n_per_m: k1,
            damping_ns_per_m: c1,
            lateral_semi_spacing_m: Some(b1),
        });
    }
    VehicleDef {
        name: "alfa-pendular".into(),
        bodies: vec![
            Body {
                name: "car".into(),
                mass_kg: 35_640.0,
                pitch_inertia_kg_m2: Some(1_475_000.0),
                x_m: -10.85,
                roll_inertia_kg_m2: Some(75_000.0),
            },
            bogie("bogie-1", -1.35),
            bogie("bogie-2", -20.35),
        ],
        suspensions,
        axles: axle_x
            .iter()
            .map(|&x| Axle {
                x_m: x,
                unsprung_mass_kg: 1711.0,
                static_load_n: 130_000.0,
                roll_inertia_kg_m2: Some(1050.0),
            })
            .collect(),
        // Not in the paper (Table 2 gives no length) nor in docs/model.md §2: left absent rather
        // than guessed.
        length_over_buffers_m: None,
        wheel_radius_m: None,
    }
}

fn freight_wagon() -> VehicleDef {
    // docs/model.md §2: a two-axle wagon, the body on primary suspensions 6 m apart; Table 2's
    // "bogie" row is not a body of such a wagon and is ignored. Roll data (assumed,
    // docs/model.md §9): I_x = 51,000 (body), 740 (wheelset) kg m², primary pairs at b_s = 1.0 m.
    let (k1, c1, b1) = (1_860_000.0, 16_739.0, 1.0);
    VehicleDef {
        name: "freight-wagon".into(),
        bodies: vec![Body {
            name: "car".into(),
            mass_kg: 41_100.0,
            pitch_inertia_kg_m2: Some(673_322.46),
            x_m: -3.0,
            roll_inertia_kg_m2: Some(51_000.0),
        }],
        suspensions: [0.0, -6.0]
            .iter()
            .enumerate()
            .map(|(j, &x)| Suspension {
                upper: "car".into(),
                lower: Attachment::Axle(j),
                x_m: x,
                stiffness_n_per_m: k1,
                damping_ns_per_m: c1,
                lateral_semi_spacing_m: Some(b1),
            })
            .collect(),
        axles: [0.0, -6.0]
            .iter()
            .map(|&x| Axle {
                x_m: x,
                unsprung_mass_kg: 1246.52,
                static_load_n: 214_000.0,
                roll_inertia_kg_m2: Some(740.0),
            })
            .collect(),
        // Not in the paper nor in docs/model.md §2: left absent rather than guessed.
        length_over_buffers_m: None,
        wheel_radius_m: None,
    }
}

/// A vehicle with its static wheel loads: what a passage needs of it. The axle load is the sum of
/// its two wheel loads; the contact stiffness of each axle is its wheels' Hertz springs in parallel.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedVehicle {
    pub def: Vehicle,
    pub wheel_loads_n: Vec<[f64; 2]>,
    /// One contact stiffness for every wheel (N/m) in place of Eq. 3 at its static load: the
    /// sensitivity study's K_h,din± (docs/studies.md "Sensitivity"). `None`: Eq. 3.
    pub wheel_contact_n_per_m: Option<f64>,
    /// Its wheel flats (docs/model.md §12): only the time-domain engine runs them.
    pub flats: Vec<FlatInput>,
}

impl LoadedVehicle {
    /// The vehicle with its catalogue axle loads, split evenly between the wheels.
    pub fn new(def: Vehicle) -> Self {
        let wheel_loads_n = def
            .axles
            .iter()
            .map(|a| [a.static_load_n / 2.0; 2])
            .collect();
        Self {
            def,
            wheel_loads_n,
            wheel_contact_n_per_m: None,
            flats: Vec::new(),
        }
    }

    /// Other static loads: one per axle (`axle_loads_n`) or two per axle, left then right, axle by
    /// axle (`wheel_loads_n`). At most one of the two may be given.
    pub fn with_loads(
        def: Vehicle,
        axle_loads_n: Option<&[f64]>,
        wheel_loads_n: Option<&[f64]>,
    ) -> Result<Self, InvalidInput> {
        match (axle_loads_n, wheel_loads_n) {
            (Some(_), Some(_)) => Err(InvalidInput::new(
                "wheel_loads_n",
                "give axle_loads_n or wheel_loads_n, not both",
            )),
            (Some(a), None) => Ok(Self::new(def.with_axle_loads(a)?)),
            (None, Some(w)) => {
                if w.len() != 2 * def.axles.len() {
                    return Err(InvalidInput::new(
                        "wheel_loads_n",
                        format!(
                            "needs two loads per axle: {} axles, {} loads",
                            def.axles.len(),
                            w.len()
                        ),
                    ));
                }
                for (i, &q) in w.iter().enumerate() {
                    require_positive(&format!("wheel_loads_n[{i}]"), q)?;
                }
                let axle: Vec<f64> = w.chunks(2).map(|c| c[0] + c[1]).collect();
                Ok(Self {
                    def: def.with_axle_loads(&axle)?,
                    wheel_loads_n: w.chunks(2).map(|c| [c[0], c[1]]).collect(),
                    wheel_contact_n_per_m: None,
                    flats: Vec::new(),
                })
            }
            (None, None) => Ok(Self::new(def)),
        }
    }

    /// The same vehicle carrying `flats`, checked against its axles (errors name `flats[i].…`).
    pub fn with_flats(mut self, flats: &[FlatInput]) -> Result<Self, InvalidInput> {
        FlatInput::check_all(flats, self.def.axles.len(), self.def.wheel_radius())?;
        self.flats = flats.to_vec();
        Ok(self)
    }

    pub fn axle_loads(&self) -> Vec<f64> {
        self.wheel_loads_n.iter().map(|w| w[0] + w[1]).collect()
    }

    /// The same vehicle with every wheel's contact spring `k_n_per_m` (N/m) instead of Eq. 3 at
    /// its static load (the static loads are kept); `field` is named if it is not positive.
    pub fn with_wheel_contact_stiffness(
        mut self,
        field: &str,
        k_n_per_m: f64,
    ) -> Result<Self, InvalidInput> {
        self.wheel_contact_n_per_m = Some(require_positive(field, k_n_per_m)?);
        Ok(self)
    }

    /// The Hertz stiffness of each wheel, left then right, from its own static wheel load
    /// (docs/model.md §3; per wheel as the two-rail model takes it, §9), or the one given by
    /// [`Self::with_wheel_contact_stiffness`].
    pub fn wheel_contact_stiffness(&self) -> Vec<[f64; 2]> {
        self.wheel_loads_n
            .iter()
            .map(|w| match self.wheel_contact_n_per_m {
                Some(k) => [k; 2],
                None => w.map(super::contact::wheel_contact_stiffness),
            })
            .collect()
    }

    /// Contact stiffness of each axle in the one-beam model (docs/model.md §3): its two wheels'
    /// Hertz springs in parallel.
    pub fn contact_stiffness(&self) -> Vec<f64> {
        self.wheel_contact_stiffness()
            .iter()
            .map(|k| k[0] + k[1])
            .collect()
    }
}

/// The moving mass's roll inertia (kg m², assumed, docs/model.md §9): whatever its mass, the
/// paper's moving mass stands for a wheelset.
pub const MOVING_MASS_ROLL_INERTIA_KG_M2: f64 = 1200.0;

/// One rigid wheelset of mass `mass_kg` carrying a constant static load (paper §5.2).
pub fn moving_mass(mass_kg: f64, load_n: f64) -> VehicleDef {
    VehicleDef {
        name: "moving-mass".into(),
        bodies: vec![],
        suspensions: vec![],
        axles: vec![Axle {
            x_m: 0.0,
            unsprung_mass_kg: mass_kg,
            static_load_n: load_n,
            roll_inertia_kg_m2: Some(MOVING_MASS_ROLL_INERTIA_KG_M2),
        }],
        length_over_buffers_m: None,
        wheel_radius_m: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_have_the_model_dofs() {
        let dofs = [
            ("alfa-pendular", 10),
            ("freight-wagon", 4),
            ("moving-mass", 1),
        ];
        for (name, n) in dofs {
            let v = VehicleDef::preset(name).unwrap().check().unwrap();
            assert_eq!(v.model().dofs(), n, "{name}");
        }
    }

    #[test]
    fn presets_have_roll_data_and_one_roll_dof_per_body_and_wheelset() {
        // Alfa Pendular: car, two bogies, four wheelsets; the wagon: body, two wheelsets.
        let dofs = [
            ("alfa-pendular", 7, vec![3, 4, 5, 6]),
            ("freight-wagon", 3, vec![1, 2]),
            ("moving-mass", 1, vec![0]),
        ];
        for (name, n, axle_dof) in dofs {
            let v = Vehicle::preset(name).unwrap();
            assert!(v.has_roll_data(), "{name}");
            let m = v.roll_model().unwrap();
            assert_eq!(m.dofs(), n, "{name}");
            assert_eq!(m.axle_dof, axle_dof, "{name}");
        }
        // The moving mass of any mass and load keeps a wheelset's roll inertia.
        assert!(Vehicle::moving_mass(500.0, 1.0e5).unwrap().has_roll_data());
    }

    #[test]
    fn moving_mass_roll_receptance_is_minus_b0_squared_over_i_omega_squared() {
        // A free wheelset of roll inertia I_x under D = F_L − F_R: I_x φ'' = b₀ D, so the wheel's
        // y = b₀ φ answers −b₀²/(I_x ω²) per unit D.
        let m = Vehicle::preset("moving-mass")
            .unwrap()
            .roll_model()
            .unwrap();
        let b0 = 0.75;
        for w in [3.0, 37.0, 900.0] {
            let a = m.receptance(w).unwrap().get(0, 0);
            let exact = -b0 * b0 / (1200.0 * w * w);
            assert!(
                (a - C::new(exact, 0.0)).norm() < 1e-12 * exact.abs(),
                "{w}: {a}"
            );
        }
    }

    /// The freight wagon with its dampers removed.
    fn undamped_wagon() -> Vehicle {
        let mut def = VehicleDef::preset("freight-wagon").unwrap();
        for s in &mut def.suspensions {
            s.damping_ns_per_m = 0.0;
        }
        def.check().unwrap()
    }

    /// The real part of `f(A)` changes sign across `w` and is a pole there.
    fn is_a_pole(f: impl Fn(f64) -> f64, w: f64) {
        let (below, above) = (f(w * (1.0 - 1e-6)), f(w * (1.0 + 1e-6)));
        assert!(below.signum() != above.signum(), "{below} {above}");
        assert!(below.abs() > 1e3 * f(0.5 * w).abs(), "{below}");
    }

    #[test]
    fn wagon_roll_modes_are_where_the_analytic_two_mass_system_puts_them() {
        // In roll the wagon is a body of I_b = 51,000 kg m² on two wheelsets of I_w = 740 kg m²,
        // each through a roll stiffness k1·b_s² = 1.86e6 N/m · (1.0 m)². Undamped, with the wheels
        // free: the body rolling against both wheelsets in phase, ω² = 2 k1 b_s² (1/I_b + 1/(2 I_w)),
        // seen by equal forcing of the two axles (A00 + A01); and the wheelsets rolling in
        // opposition with the body still, ω² = k1 b_s²/I_w, seen by opposite forcing (A00 − A01).
        let m = undamped_wagon().roll_model().unwrap();
        let (k_roll, i_b, i_w): (f64, f64, f64) = (1.86e6 * 1.0 * 1.0, 51_000.0, 740.0);
        let w_in_phase: f64 = (2.0 * k_roll * (1.0 / i_b + 1.0 / (2.0 * i_w))).sqrt();
        let w_opposed: f64 = (k_roll / i_w).sqrt();
        let a = |w: f64| m.receptance(w).unwrap();
        is_a_pole(|w| (a(w).get(0, 0) + a(w).get(0, 1)).re, w_in_phase);
        is_a_pole(|w| (a(w).get(0, 0) - a(w).get(0, 1)).re, w_opposed);
        // Held at the wheels the body rolls at ω² = 2 k1 b_s²/I_b: an antiresonance (a zero) of the
        // in-phase receptance.
        let w_held: f64 = (2.0 * k_roll / i_b).sqrt();
        let sym = |w: f64| (a(w).get(0, 0) + a(w).get(0, 1)).re;
        let (below, above) = (sym(w_held * (1.0 - 1e-6)), sym(w_held * (1.0 + 1e-6)));
        assert!(below.signum() != above.signum(), "{below} {above}");
        assert!(below.abs() < 1e-3 * sym(0.5 * w_held).abs(), "{below}");
        // Three DOFs, no pitch: the rigid-body roll and these two modes are all there is.
        assert_eq!(m.dofs(), 3);
    }

    /// The freight wagon as a user would define it without roll data.
    fn wagon_without_roll_data() -> VehicleDef {
        let mut def = VehicleDef::preset("freight-wagon").unwrap();
        def.name = "my-wagon".into();
        def.bodies
            .iter_mut()
            .for_each(|b| b.roll_inertia_kg_m2 = None);
        def.axles
            .iter_mut()
            .for_each(|a| a.roll_inertia_kg_m2 = None);
        def.suspensions
            .iter_mut()
            .for_each(|s| s.lateral_semi_spacing_m = None);
        def
    }

    #[test]
    fn a_vehicle_without_roll_data_is_refused_by_the_roll_model_only() {
        let mut def = wagon_without_roll_data();
        let v = def.clone().check().unwrap();
        assert!(!v.has_roll_data());
        let e = v.roll_model().unwrap_err();
        assert_eq!(e.field, "vehicle.bodies[0].roll_inertia_kg_m2");
        assert!(e.message.contains("two-rail"), "{}", e.message);
        // The bounce model does not see roll data: the same matrices as the preset's.
        let bounce = v.model();
        let preset = Vehicle::preset("freight-wagon").unwrap().model();
        assert_eq!(bounce.mass, preset.mass);
        assert_eq!(bounce.stiffness, preset.stiffness);
        assert_eq!(bounce.damping, preset.damping);
        assert_eq!(bounce.axle_dof, preset.axle_dof);
        // The first missing field, in order: bodies, then axles, then suspensions.
        def.bodies[0].roll_inertia_kg_m2 = Some(51_000.0);
        def.axles[0].roll_inertia_kg_m2 = Some(740.0);
        let e = def.clone().check().unwrap().roll_model().unwrap_err();
        assert_eq!(e.field, "vehicle.axles[1].roll_inertia_kg_m2");
        def.axles[1].roll_inertia_kg_m2 = Some(740.0);
        def.suspensions[0].lateral_semi_spacing_m = Some(1.0);
        let e = def.clone().check().unwrap().roll_model().unwrap_err();
        assert_eq!(e.field, "vehicle.suspensions[1].lateral_semi_spacing_m");
        def.suspensions[1].lateral_semi_spacing_m = Some(1.0);
        assert!(def.check().unwrap().has_roll_data());
    }

    #[test]
    fn roll_data_is_checked_when_given() {
        let field = |f: &dyn Fn(&mut VehicleDef)| {
            let mut d = VehicleDef::preset("alfa-pendular").unwrap();
            f(&mut d);
            d.validate().unwrap_err().field
        };
        assert_eq!(
            field(&|d| d.bodies[2].roll_inertia_kg_m2 = Some(0.0)),
            "bodies[2].roll_inertia_kg_m2"
        );
        assert_eq!(
            field(&|d| d.bodies[0].roll_inertia_kg_m2 = Some(7.5e10)), // kg cm² slip
            "bodies[0].roll_inertia_kg_m2"
        );
        assert_eq!(
            field(&|d| d.axles[3].roll_inertia_kg_m2 = Some(f64::INFINITY)),
            "axles[3].roll_inertia_kg_m2"
        );
        assert_eq!(
            field(&|d| d.axles[1].roll_inertia_kg_m2 = Some(1.05e6)), // g m² slip
            "axles[1].roll_inertia_kg_m2"
        );
        assert_eq!(
            field(&|d| d.suspensions[4].lateral_semi_spacing_m = Some(-1.0)),
            "suspensions[4].lateral_semi_spacing_m"
        );
        assert_eq!(
            field(&|d| d.suspensions[0].lateral_semi_spacing_m = Some(1000.0)), // mm
            "suspensions[0].lateral_semi_spacing_m"
        );
        // At the bounds, accepted.
        let mut d = VehicleDef::preset("alfa-pendular").unwrap();
        d.bodies[0].roll_inertia_kg_m2 = Some(MAX_BODY_ROLL_INERTIA_KG_M2);
        d.axles[0].roll_inertia_kg_m2 = Some(MAX_WHEELSET_ROLL_INERTIA_KG_M2);
        d.suspensions[0].lateral_semi_spacing_m = Some(MAX_LATERAL_SEMI_SPACING_M);
        assert!(d.validate().is_ok());
    }

    #[test]
    fn roll_scales_with_the_lateral_semi_spacing_squared() {
        // Doubling every b_s quadruples every roll stiffness: the in-phase roll mode of the
        // undamped wagon moves by a factor 2.
        let mut def = undamped_wagon().def().clone();
        for s in &mut def.suspensions {
            s.lateral_semi_spacing_m = Some(2.0);
        }
        let m = def.check().unwrap().roll_model().unwrap();
        let w = 2.0 * (2.0 * 1.86e6 * (1.0 / 51_000.0 + 1.0 / (2.0 * 740.0_f64))).sqrt();
        is_a_pole(
            |w| {
                let a = m.receptance(w).unwrap();
                (a.get(0, 0) + a.get(0, 1)).re
            },
            w,
        );
    }

    #[test]
    fn a_document_without_roll_data_round_trips_unchanged() {
        let doc = serde_json::json!({
            "name": "my-wagon",
            "bodies": [{"name": "car", "mass_kg": 41100.0, "pitch_inertia_kg_m2": 673322.46,
                        "x_m": -3.0}],
            "suspensions": [
                {"upper": "car", "lower": {"axle": 0}, "x_m": 0.0,
                 "stiffness_n_per_m": 1.86e6, "damping_ns_per_m": 16739.0},
                {"upper": "car", "lower": {"axle": 1}, "x_m": -6.0,
                 "stiffness_n_per_m": 1.86e6, "damping_ns_per_m": 16739.0}
            ],
            "axles": [
                {"x_m": 0.0, "unsprung_mass_kg": 1246.52, "static_load_n": 214000.0},
                {"x_m": -6.0, "unsprung_mass_kg": 1246.52, "static_load_n": 214000.0}
            ]
        });
        let v: Vehicle = serde_json::from_value(doc.clone()).unwrap();
        assert_eq!(*v.def(), wagon_without_roll_data());
        assert_eq!(serde_json::to_value(&v).unwrap(), doc);
        // With roll data, the fields are written and read back.
        let preset = Vehicle::preset("freight-wagon").unwrap();
        let text = serde_json::to_value(&preset).unwrap();
        assert_eq!(text["bodies"][0]["roll_inertia_kg_m2"], 51_000.0);
        assert_eq!(text["axles"][1]["roll_inertia_kg_m2"], 740.0);
        assert_eq!(text["suspensions"][0]["lateral_semi_spacing_m"], 1.0);
        assert_eq!(serde_json::from_value::<Vehicle>(text).unwrap(), preset);
    }

    #[test]
    fn contact_stiffness_is_each_wheels_hertz_spring() {
        use super::super::contact::hertz_stiffness;
        let v = Vehicle::preset("freight-wagon").unwrap();
        let lv =
            LoadedVehicle::with_loads(v, None, Some(&[120_000.0, 94_000.0, 107_000.0, 107_000.0]))
                .unwrap();
        let k = |q: f64| hertz_stiffness(q, 0.3543, 2.0e11, 0.3);
        let wheels = lv.wheel_contact_stiffness();
        assert_eq!(wheels.len(), 2);
        for (got, q) in wheels.iter().flatten().zip([120e3, 94e3, 107e3, 107e3]) {
            assert!((got / k(q) - 1.0).abs() < 1e-12, "{q}: {got}");
        }
        // The heavier wheel is the stiffer, by the cube root of the load ratio.
        assert!((wheels[0][0] / wheels[0][1] - (120.0_f64 / 94.0).cbrt()).abs() < 1e-12);
        // One-beam axle: the two in parallel; an even split is exactly 2 K_h(Q/2).
        let axle = lv.contact_stiffness();
        assert!((axle[0] / (k(120e3) + k(94e3)) - 1.0).abs() < 1e-12);
        assert!((axle[1] / (2.0 * k(107e3)) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn a_given_contact_stiffness_replaces_eq_3_and_keeps_the_loads() {
        use super::super::contact::wheel_contact_stiffness;
        let lv = LoadedVehicle::new(Vehicle::preset("alfa-pendular").unwrap());
        // Table 4's K_h,din+ for class 1 (1.282e6 kN/m) is Eq. 3 at 65 kN · (1.282/1.186)³.
        let k = wheel_contact_stiffness(65_000.0 * (1.282_f64 / 1.186).powi(3));
        let given = lv.clone().with_wheel_contact_stiffness("k", k).unwrap();
        assert_eq!(given.axle_loads(), lv.axle_loads());
        for a in given.contact_stiffness() {
            assert!((a / 2.564e9 - 1.0).abs() < 1e-3, "{a}");
        }
        let e = lv.with_wheel_contact_stiffness("contact", 0.0).unwrap_err();
        assert_eq!(e.field, "contact");
    }

    #[test]
    fn running_gears_are_the_bogies_or_single_axles() {
        let gears = |n: &str| Vehicle::preset(n).unwrap().running_gears();
        // Alfa Pendular: two bogies of two axles (docs/model.md §2).
        assert_eq!(gears("alfa-pendular"), vec![vec![0, 1], vec![2, 3]]);
        // The two-axle wagon's axles hang straight below the car body.
        assert_eq!(gears("freight-wagon"), vec![vec![0], vec![1]]);
        assert_eq!(gears("moving-mass"), vec![vec![0]]);
    }

    #[test]
    fn length_over_buffers_is_checked_against_the_axle_span() {
        let mut d = VehicleDef::preset("alfa-pendular").unwrap();
        d.length_over_buffers_m = Some(21.0); // below the 21.7 m axle span
        assert_eq!(d.validate().unwrap_err().field, "length_over_buffers_m");
        d.length_over_buffers_m = Some(f64::NAN);
        assert_eq!(d.validate().unwrap_err().field, "length_over_buffers_m");
        d.length_over_buffers_m = Some(100.5);
        assert_eq!(d.validate().unwrap_err().field, "length_over_buffers_m");
        d.length_over_buffers_m = Some(25.0);
        assert!(d.validate().is_ok());
        // Absent stays absent in the document; present round-trips.
        let v: serde_json::Value = serde_json::to_value(&d).unwrap();
        assert_eq!(v["length_over_buffers_m"], 25.0);
        d.length_over_buffers_m = None;
        let v: serde_json::Value = serde_json::to_value(&d).unwrap();
        assert!(v.get("length_over_buffers_m").is_none());
    }

    #[test]
    fn moving_mass_receptance_is_minus_one_over_m_omega_squared() {
        let m = Vehicle::preset("moving-mass").unwrap().model();
        let w = 37.0;
        let a = m.receptance(w).unwrap().get(0, 0);
        assert!((a - C::new(-1.0 / (2003.0 * w * w), 0.0)).norm() < 1e-18);
    }

    #[test]
    fn a_free_vehicle_is_singular_at_rest() {
        let m = Vehicle::preset("freight-wagon").unwrap().model();
        assert!(m.receptance(0.0).is_none());
    }

    #[test]
    fn wagon_bounce_mode_is_where_the_analytic_two_mass_system_puts_it() {
        // Undamped, the wagon's symmetric (bounce) mode with the wheelsets free is a two-mass
        // oscillator: ω² = 2 k1 (1/M_c + 1/(2 m_w)). The wheel receptance under symmetric forcing,
        // A00 + A01, has a simple pole there and changes sign across it.
        let mut def = VehicleDef::preset("freight-wagon").unwrap();
        for s in &mut def.suspensions {
            s.damping_ns_per_m = 0.0;
        }
        let m = def.check().unwrap().model();
        let w = (2.0 * 1.86e6 * (1.0 / 41_100.0 + 1.0 / (2.0 * 1246.52_f64))).sqrt();
        let sym = |w: f64| {
            let a = m.receptance(w).unwrap();
            (a.get(0, 0) + a.get(0, 1)).re
        };
        let (below, above) = (sym(w * (1.0 - 1e-6)), sym(w * (1.0 + 1e-6)));
        assert!(below.signum() != above.signum(), "{below} {above}");
        assert!(below.abs() > 1e3 * sym(0.5 * w).abs());
    }
}
