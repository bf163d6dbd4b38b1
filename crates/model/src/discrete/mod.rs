//! The second engine (docs/model.md §11): a finite rail beam on discrete supports, stepped in
//! time with every wheel of a train in nonlinear Hertz (or linear) contact.
//!
//! One concept per file:
//!
//! - [`track`]: the supports' chain (pads, sleeper, ballast rod over a bay, foundation) and the
//!   beam's finite-element mesh over a window of bays;
//! - [`banded`]: the symmetric banded matrices and their Cholesky factor (each step linear in the
//!   unknowns);
//! - [`dense`]: the small dense matrices of the vehicles and of one vehicle's contacts;
//! - [`contact`]: the contact law and its Newton solve;
//! - [`engine`]: the time stepping of a train over the moving window, and its outputs (contact
//!   forces, pair signals and readings as docs/model.md §6 defines them on the real track);
//! - [`springs`]: the static deflection of a beam on discrete springs by transfer matrices, the
//!   independent check of the mesh.

// Matrix code indexes rows and columns together; iterators would hide the algebra.
#![allow(clippy::needless_range_loop)]

pub mod banded;
pub mod chunks;
pub mod contact;
pub mod dense;
pub mod engine;
pub mod springs;
pub mod track;

pub use contact::ContactLaw;

use serde::{Deserialize, Serialize};

/// What the rail stands on in a run (docs/interface.md "Discrete support").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[cfg_attr(feature = "schema", derive(utoipa::ToSchema))]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum Support {
    /// The infinite, invariant track of docs/model.md §1: the frequency–wavenumber engine.
    #[default]
    Continuous,
    /// Sleepers every d: the time-domain engine of docs/model.md §11.
    Discrete,
}

impl Support {
    pub fn as_str(self) -> &'static str {
        crate::variant::variant_name(&self)
    }

    pub fn is_continuous(&self) -> bool {
        *self == Self::Continuous
    }
}

/// The engine of a simulation or a calibration: the support and, on discrete support, the
/// contact law (default Hertz there; continuous support is linear by construction).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct EngineChoice {
    pub support: Support,
    pub contact: Option<ContactLaw>,
}

impl EngineChoice {
    /// The choice checked: continuous support takes linear contact only (errors name `contact`).
    pub fn checked(
        support: Support,
        contact: Option<ContactLaw>,
    ) -> Result<Self, crate::InvalidInput> {
        if support == Support::Continuous && contact == Some(ContactLaw::Hertz) {
            return Err(crate::InvalidInput::new(
                "contact",
                "hertz contact needs discrete support (support: discrete): the frequency-wavenumber engine is linear",
            ));
        }
        Ok(Self { support, contact })
    }

    /// The contact law a discrete run uses.
    pub fn contact_law(&self) -> ContactLaw {
        self.contact.unwrap_or(ContactLaw::Hertz)
    }
}
pub use engine::{EngineOptions, Record, Run, RunOutput, Strike};
pub use track::{DiscreteTrack, Mesh};

impl Mesh {
    /// The rail's static deflection at `at_m` (m from the window's first sleeper) under a load
    /// `load_n` at `load_m`: the stiffness matrix alone, the engine's static start.
    pub fn static_deflection(&self, load_m: f64, load_n: f64, at_m: &[f64]) -> Option<Vec<f64>> {
        let k = self.matrices().stiffness;
        let f = k.cholesky()?;
        let locate = |x: f64| {
            let e = ((x / self.h).floor().max(0.0) as usize).min(self.nodes() - 2);
            let xi = ((x - e as f64 * self.h) / self.h).clamp(0.0, 1.0);
            (
                self.node_dof(e),
                self.node_dof(e + 1),
                track::shape(xi, self.h),
            )
        };
        let mut rhs = vec![0.0; self.dofs];
        let (a, b, n) = locate(load_m);
        for (i, s) in [a, a + 1, b, b + 1].into_iter().zip(n) {
            rhs[i] += s * load_n;
        }
        f.solve(&mut rhs);
        Some(
            at_m.iter()
                .map(|&x| {
                    let (a, b, n) = locate(x);
                    n[0] * rhs[a] + n[1] * rhs[a + 1] + n[2] * rhs[b] + n[3] * rhs[b + 1]
                })
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::interaction::PassageSetup;
    use crate::site::{Site, SiteInput};
    use crate::track::{Track, TrackInput};
    use crate::train::Train;
    use crate::unevenness::{Harmonic, Profile};
    use crate::vehicle::{LoadedVehicle, Vehicle};

    /// The mesh's static deflection under a load at a support and mid-span against the
    /// transfer-matrix solution of an infinite beam on discrete springs.
    #[test]
    fn a_static_load_deflects_the_rail_as_a_beam_on_discrete_springs() {
        let t = DiscreteTrack::from_input(&TrackInput::default(), 50.0).unwrap();
        let k = t.support_stiffness();
        let d = t.spacing_m;
        let mesh = Mesh::new(t.clone(), 80, ELEMENTS);
        let centre = 40.0 * d;
        for offset in [0.0, 0.5 * d, 0.2 * d] {
            let at: Vec<f64> = [-2.0, -0.9, -0.3, 0.0, 0.1, 0.45, 1.3, 3.0]
                .iter()
                .map(|x| centre + offset + x)
                .collect();
            let fe = mesh.static_deflection(centre + offset, 1e5, &at).unwrap();
            let rel: Vec<f64> = at.iter().map(|x| x - centre).collect();
            let exact =
                springs::discrete_springs_deflection(t.bending_stiffness, k, d, 1e5, offset, &rel);
            let w0 = exact[3].abs().max(exact[4].abs());
            for (i, (a, b)) in fe.iter().zip(&exact).enumerate() {
                assert!(
                    (a - b).abs() < 1e-4 * w0,
                    "offset {offset} x {}: mesh {a} vs transfer matrices {b}",
                    rel[i]
                );
            }
        }
    }

    const ELEMENTS: usize = 6;

    fn site(d: f64) -> Site {
        Site::from_input(&SiteInput {
            start_m: 0.0,
            sleeper_spacing_m: d,
            gap_m: 0.4 * d,
            ..SiteInput::default()
        })
        .unwrap()
    }

    /// The peer STEM's case (docs/model.md §11): rails on pads of 3e7 N/m and 3e4 N s/m per rail
    /// seat on fixed sleepers at 0.6 m, the moving mass of 2003 kg under 195 kN at 40 m/s, smooth
    /// rail, linear contact: its contact force swings by 980 N at the sleeper period.
    #[test]
    fn the_moving_mass_swings_at_the_sleeper_period_as_stem_records() {
        let t = DiscreteTrack::from_input(&stem_track(), 66.7).unwrap();
        assert_eq!(t.links.len(), 1);
        assert_eq!(t.links[0].stiffness_n_per_m, 2.0 * 3e7);
        let amp = sleeper_swing(&t, 40.0);
        eprintln!("STEM case: sleeper-period amplitude {amp:.1} N");
        assert!((amp - 980.0).abs() < 98.0, "{amp} N against STEM's 980 N");
    }

    /// A run of the moving mass over smooth rail with `flats` on its wheel, its contact force
    /// wanted at `xs`.
    fn flat_run(
        t: &DiscreteTrack,
        v: f64,
        flats: &[(usize, crate::flat::Flat)],
        xs: &[f64],
        max_step_s: f64,
    ) -> RunOutput {
        let train = Train::single(LoadedVehicle::new(Vehicle::preset("moving-mass").unwrap()));
        let profile = Profile {
            harmonics: vec![],
            cross_level: vec![],
        };
        let s = site(t.spacing_m);
        Run {
            track: t,
            train: &train,
            speed_mps: v,
            profile: &profile,
            site: &s,
            record: None,
            force_x_m: xs,
            history: false,
            start_forces: None,
            flats,
            options: EngineOptions {
                max_step_s,
                ..EngineOptions::default()
            },
        }
        .run()
        .unwrap()
    }

    /// The quasi-static limit of a rounded flat (docs/model.md §12): a slow wheel follows the
    /// haversine dip of depth D and length L, so at its centre the contact force exceeds the
    /// flat-free one by M v² D 2π²/L². Stiff pads on fixed sleepers put the wheel's natural
    /// frequency on the rail far above the dip's (v/L = 5 Hz), and their damping (half of
    /// critical for the wheel on them) stills the ring that the dip's curvature, which jumps at
    /// its edges, starts.
    #[test]
    fn a_slow_wheel_follows_a_rounded_flat() {
        let input = TrackInput {
            railpad: Some(crate::track::RailpadInput {
                stiffness_n_per_m: 1e9,
                damping_ns_per_m: 7e5,
            }),
            ..stem_track()
        };
        let t = DiscreteTrack::from_input(&input, 50.0).unwrap();
        let (v, l) = (0.5, 0.1);
        let centre = 1.0;
        let flat =
            crate::flat::Flat::new(l, 0.46, crate::flat::FlatShape::Rounded, centre).unwrap();
        let xs = [centre];
        let with = flat_run(&t, v, &[(0, flat)], &xs, 2.5e-4);
        let without = flat_run(&t, v, &[], &xs, 2.5e-4);
        let rise = with.contact_force_n[0][0] - without.contact_force_n[0][0];
        let m = crate::vehicle::MOVING_MASS_KG;
        let expected = m * v * v * flat.depth_m() * 2.0 * std::f64::consts::PI.powi(2) / (l * l);
        eprintln!("quasi-static flat: rise {rise:.1} N, M v² D 2π²/L² {expected:.1} N");
        assert!(
            (rise - expected).abs() < 0.01 * expected,
            "{rise} N against {expected} N"
        );
        // The strike: once, its peak at the centre.
        assert_eq!(with.strikes.len(), 1, "{:?}", with.strikes);
        let s = with.strikes[0];
        assert!((s.centre_x_m - centre).abs() < 1e-9, "{s:?}");
        assert!((s.x_m - centre).abs() < 0.01, "{s:?}");
        assert!(
            (s.peak_n - with.contact_force_n[0][0]).abs() < 0.01 * expected,
            "{s:?}"
        );
        assert!(without.strikes.is_empty());
    }

    /// At speed the wheel leaves the rail in the flat and strikes it: on the default track a
    /// 60 mm rounded flat at 40 m/s unloads the moving mass's wheel to 0 and strikes with more
    /// than twice its load; the strike recurs every 2πR, and halving the time step (from
    /// [`engine::STEPS_PER_FLAT`] steps across the flat) moves its peak by less than 1 %.
    #[test]
    fn a_fast_wheel_leaves_the_rail_in_a_flat_and_strikes_it() {
        let t = DiscreteTrack::from_input(&TrackInput::default(), 66.7).unwrap();
        let flat =
            crate::flat::Flat::new(0.06, 0.46, crate::flat::FlatShape::Rounded, 0.3).unwrap();
        let xs: Vec<f64> = (0..600).map(|i| -2.0 + 0.01 * i as f64).collect();
        let v = 40.0;
        let step = flat.length_m / (engine::STEPS_PER_FLAT * v);
        let a = flat_run(&t, v, &[(0, flat)], &xs, 2.5e-4);
        let b = flat_run(&t, v, &[(0, flat)], &xs, 0.5 * step);
        assert!((a.step_s - step).abs() < 1e-12 * step, "{}", a.step_s);
        let q = crate::vehicle::MOVING_MASS_LOAD_N;
        assert_eq!(a.force_range_n[0].0, 0.0, "the wheel never left the rail");
        assert!(a.strikes.len() >= 2, "{:?}", a.strikes);
        for w in a.strikes.windows(2) {
            assert!((w[1].centre_x_m - w[0].centre_x_m - flat.circumference_m()).abs() < 1e-9);
        }
        for (s, r) in a.strikes.iter().zip(&b.strikes) {
            eprintln!(
                "strike at {:.3} m: peak {:.1} kN at {:.3} m; half the step {:.1} kN",
                s.centre_x_m,
                s.peak_n / 1e3,
                s.x_m,
                r.peak_n / 1e3
            );
            assert!(s.peak_n > 2.0 * q, "{s:?}");
            assert!(s.x_m > s.centre_x_m && s.x_m < s.centre_x_m + 0.25, "{s:?}");
            assert!((s.peak_n - r.peak_n).abs() < 0.01 * r.peak_n, "{s:?} {r:?}");
        }
    }

    /// STEM's track as a track document: the default rails on pads of 3e7 N/m and 3e4 N s/m per
    /// rail seat, sleeper, ballast and foundation null (fixed sleepers).
    fn stem_track() -> TrackInput {
        TrackInput {
            railpad: Some(crate::track::RailpadInput {
                stiffness_n_per_m: 3e7,
                damping_ns_per_m: 3e4,
            }),
            sleeper: None,
            ballast: None,
            foundation: None,
            ..TrackInput::default()
        }
    }

    /// Pads on rigid ground in the continuous engine: the bed is the pads per metre, and the
    /// static deflection under a load is Zimmermann's with k = rails · k_p / d; a rail on nothing
    /// at all is refused, naming `foundation`.
    #[test]
    fn pads_on_rigid_ground_are_a_bed_of_pads() {
        let t = Track::from_input(&stem_track()).unwrap();
        let k = 2.0 * 3e7 / 0.6;
        assert!((t.quasi_static_stiffness() - k).abs() < 1e-6 * k);
        let z = t.support_stiffness(2.0 * std::f64::consts::PI * 30.0);
        assert!((z.re - k).abs() < 1e-6 * k, "{z}");
        assert!((z.im - 2.0 * 3e4 / 0.6 * 2.0 * std::f64::consts::PI * 30.0).abs() < 1e-3 * z.im);
        let none = TrackInput {
            railpad: None,
            ..stem_track()
        };
        assert_eq!(Track::from_input(&none).unwrap_err().field, "foundation");
    }

    /// The amplitude of the sinusoid at the sleeper period fitted to the moving mass's contact
    /// force over the steady part of a run on smooth rail (N).
    fn sleeper_swing(t: &DiscreteTrack, v: f64) -> f64 {
        let train = Train::single(LoadedVehicle::new(Vehicle::preset("moving-mass").unwrap()));
        let profile = Profile {
            harmonics: vec![],
            cross_level: vec![],
        };
        let s = site(t.spacing_m);
        let run = Run {
            track: t,
            train: &train,
            speed_mps: v,
            profile: &profile,
            site: &s,
            record: None,
            force_x_m: &[],
            history: true,
            start_forces: None,
            flats: &[],
            options: EngineOptions {
                contact: ContactLaw::Linear,
                ..EngineOptions::default()
            },
        };
        let out = run.run().unwrap();
        let (times, forces) = out.history.unwrap();
        let w = 2.0 * std::f64::consts::PI * v / t.spacing_m;
        // Least squares of f − mean against cos and sin of the sleeper period, after the run-in.
        let steady: Vec<(f64, f64)> = times
            .iter()
            .zip(&forces[0])
            .filter(|(t, _)| **t > times[0] + 0.2)
            .map(|(&t, &f)| (t, f))
            .collect();
        let mean = steady.iter().map(|p| p.1).sum::<f64>() / steady.len() as f64;
        let (mut sc, mut ss, mut cc, mut s2) = (0.0, 0.0, 0.0, 0.0);
        for &(ti, f) in &steady {
            let (c, s) = ((w * ti).cos(), (w * ti).sin());
            sc += (f - mean) * c;
            ss += (f - mean) * s;
            cc += c * c;
            s2 += s * s;
        }
        let (a, b) = (sc / cc, ss / s2);
        a.hypot(b)
    }

    /// A run against the frequency–wavenumber engine: linear contact, 2 elements a bay (the close
    /// sleepers' 5 cm), the vehicles started from `start`, the contact force at `xs`.
    fn linear_coarse_run(
        track: &DiscreteTrack,
        (train, v): (&Train, f64),
        profile: &Profile,
        site: &Site,
        xs: &[f64],
        start: &[Vec<num_complex::Complex64>],
    ) -> RunOutput {
        Run {
            track,
            train,
            speed_mps: v,
            profile,
            site,
            record: None,
            force_x_m: xs,
            history: false,
            start_forces: Some(start),
            flats: &[],
            options: EngineOptions {
                contact: ContactLaw::Linear,
                elements_per_bay: 2,
                ..EngineOptions::default()
            },
        }
        .run()
        .unwrap()
    }

    /// The default track with sleepers every d (the per-metre values kept, the ballast's loss
    /// factor 0, which the continuous engine takes at every frequency and the discrete at one):
    /// the continuous track and its discrete twin.
    fn close_sleepers(d: f64) -> (Track, DiscreteTrack) {
        let scale = d / 0.6;
        let mut input = TrackInput {
            sleeper_spacing_m: d,
            ..TrackInput::default()
        };
        if let Some(p) = input.railpad.as_mut() {
            p.stiffness_n_per_m *= scale;
            p.damping_ns_per_m *= scale;
        }
        if let Some(s) = input.sleeper.as_mut() {
            s.mass_kg *= scale;
        }
        if let Some(b) = input.ballast.as_mut() {
            b.loss_factor = 0.0;
        }
        let track = Track::from_input(&input).unwrap();
        let discrete = DiscreteTrack::from_track(&track, d, 50.0);
        (track, discrete)
    }

    /// As the sleepers close up (d → 0, per-metre values kept), the moving mass over one harmonic
    /// of unevenness meets the contact force of the frequency–wavenumber engine.
    #[test]
    fn close_sleepers_meet_the_continuous_engine_on_one_harmonic() {
        let d = 0.1;
        let (track, discrete) = close_sleepers(d);
        let vehicle = LoadedVehicle::new(Vehicle::preset("moving-mass").unwrap());
        let train = Train::single(vehicle.clone());
        let (v, k) = (20.0, 2.0 * std::f64::consts::PI / 3.0);
        let profile = Profile {
            harmonics: vec![Harmonic {
                wavenumber_rad_m: k,
                amplitude_m: 1e-3,
                phase_rad: 0.3,
            }],
            cross_level: vec![],
        };
        let setup = PassageSetup::new(&track, &vehicle, v, &[k], 0.25, false).unwrap();
        let phasors = setup.phasors(&profile).unwrap();
        let s = site(d);
        let xs: Vec<f64> = (0..300).map(|i| -3.0 + 0.02 * i as f64).collect();
        let run = Run {
            track: &discrete,
            train: &train,
            speed_mps: v,
            profile: &profile,
            site: &s,
            record: None,
            force_x_m: &xs,
            history: false,
            start_forces: None,
            flats: &[],
            options: EngineOptions {
                contact: ContactLaw::Linear,
                elements_per_bay: 2,
                ..EngineOptions::default()
            },
        };
        let out = run.run().unwrap();
        let q = setup.static_loads_n[0];
        let mut amp: f64 = 0.0;
        let mut err: f64 = 0.0;
        for (i, &x) in xs.iter().enumerate() {
            let c = setup.contact_force(&phasors, 0, x) - q;
            let t = out.contact_force_n[0][i] - q;
            amp = amp.max(c.abs());
            err = err.max((t - c).abs());
        }
        eprintln!("continuous limit: amplitude {amp:.1} N, largest difference {err:.2} N");
        assert!(err < 0.01 * amp, "{err} N against an amplitude of {amp} N");
    }

    /// At a two-rail site, as the sleepers close up, each wheel's force over one harmonic of r
    /// and one of cross level, the wheel loads unequal (60/40), meets the frequency–wavenumber
    /// engine's two-rail solution: bounce and roll, each rail its half-track.
    #[test]
    fn close_sleepers_meet_the_two_rail_engine_in_bounce_and_roll() {
        let d = 0.1;
        let (track, discrete) = close_sleepers(d);
        let base = Vehicle::preset("moving-mass").unwrap();
        let q = base.axles[0].static_load_n;
        let vehicle = LoadedVehicle::with_loads(base, None, Some(&[0.6 * q, 0.4 * q])).unwrap();
        let train = Train::single(vehicle);
        let v = 20.0;
        let (kr, kc) = (
            2.0 * std::f64::consts::PI / 3.0,
            2.0 * std::f64::consts::PI / 2.2,
        );
        let profile = Profile {
            harmonics: vec![Harmonic {
                wavenumber_rad_m: kr,
                amplitude_m: 1e-3,
                phase_rad: 0.3,
            }],
            cross_level: vec![Harmonic {
                wavenumber_rad_m: kc,
                amplitude_m: 1e-3,
                phase_rad: -1.1,
            }],
        };
        let s = Site::from_input(&SiteInput {
            start_m: 0.0,
            sleeper_spacing_m: d,
            gap_m: 0.4 * d,
            rails: crate::site::Rails::Both,
            ..SiteInput::default()
        })
        .unwrap();
        let setup =
            crate::rails::TwoRailSetup::for_train(&track, &train, v, &[kr], &[kc], s.gap_m, false)
                .unwrap();
        let phasors = setup.phasors(&profile).unwrap();
        // Per harmonic (r's, then c's), contact 2j + r.
        let start: Vec<Vec<num_complex::Complex64>> = (0..phasors.len())
            .map(|k| {
                (0..setup.axles())
                    .flat_map(|j| {
                        crate::rails::Rail::BOTH
                            .map(|r| setup.rail(r).harmonics[k].force[j] * phasors[k])
                    })
                    .collect()
            })
            .collect();
        let xs: Vec<f64> = (0..300).map(|i| -3.0 + 0.02 * i as f64).collect();
        let out = linear_coarse_run(&discrete, (&train, v), &profile, &s, &xs, &start);
        assert_eq!(out.contact_force_n.len(), 2);
        for rail in crate::rails::Rail::BOTH {
            let (mut amp, mut err): (f64, f64) = (0.0, 0.0);
            let q = setup.rail(rail).static_loads_n[0];
            for (i, &x) in xs.iter().enumerate() {
                let c = setup.contact_force(&phasors, rail, 0, x) - q;
                amp = amp.max(c.abs());
                err = err.max((out.contact_force_n[rail.index()][i] - q - c).abs());
            }
            eprintln!("two rails, {rail:?}: amplitude {amp:.1} N, largest difference {err:.2} N");
            assert!(
                err < 0.01 * amp,
                "{rail:?}: {err} N against an amplitude of {amp} N"
            );
        }
    }

    /// A passage of the Alfa Pendular at 40 m/s over a class-7 profile: halving the time step
    /// changes every reading by less than 5e-5 of the axle load, and the changes shrink.
    #[test]
    fn the_time_step_is_converged() {
        let t = DiscreteTrack::from_input(&TrackInput::default(), 66.7).unwrap();
        let train = Train::single(LoadedVehicle::new(
            Vehicle::preset("alfa-pendular").unwrap(),
        ));
        let class = crate::unevenness::TrackClass::parse("class", 7).unwrap();
        let profile = Profile::synthetic(class, 3, 0);
        let s = site(0.6);
        let readings = |step: f64| {
            Run {
                track: &t,
                train: &train,
                speed_mps: 40.0,
                profile: &profile,
                site: &s,
                record: None,
                force_x_m: &[],
                history: false,
                start_forces: None,
                flats: &[],
                options: EngineOptions {
                    max_step_s: step,
                    ..EngineOptions::default()
                },
            }
            .run()
            .unwrap()
            .readings_n
        };
        let (a, b, c) = (readings(5e-4), readings(2.5e-4), readings(1.25e-4));
        let diff = |x: &[Vec<f64>], y: &[Vec<f64>]| {
            x.iter()
                .flatten()
                .zip(y.iter().flatten())
                .map(|(p, q)| (p - q).abs())
                .fold(0.0, f64::max)
        };
        let (coarse, fine) = (diff(&a, &b), diff(&b, &c));
        eprintln!(
            "time step: 5e-4 → 2.5e-4 moves a reading by {coarse:.2} N, 2.5e-4 → 1.25e-4 by {fine:.2} N"
        );
        assert!(fine < 5e-5 * 130_000.0, "{fine} N");
        assert!(fine < coarse, "{fine} N after {coarse} N");
    }

    /// Finer beam elements: the moving mass's mean reading at the cribs at 40 m/s with 6 and 12
    /// elements per bay is within 1e-4 of the axle load of that with 24; 3 are not enough.
    #[test]
    fn the_mesh_is_converged() {
        let t = DiscreteTrack::from_input(&TrackInput::default(), 66.7).unwrap();
        let train = Train::single(LoadedVehicle::new(Vehicle::preset("moving-mass").unwrap()));
        let profile = Profile {
            harmonics: vec![],
            cross_level: vec![],
        };
        let s = site(0.6);
        let mean_reading = |per_bay: usize| {
            let r = Run {
                track: &t,
                train: &train,
                speed_mps: 40.0,
                profile: &profile,
                site: &s,
                record: None,
                force_x_m: &[],
                history: false,
                start_forces: None,
                flats: &[],
                options: EngineOptions {
                    elements_per_bay: per_bay,
                    ..EngineOptions::default()
                },
            }
            .run()
            .unwrap()
            .readings_n;
            r[0].iter().sum::<f64>() / r[0].len() as f64
        };
        let (a, b, c, d) = (
            mean_reading(3),
            mean_reading(6),
            mean_reading(12),
            mean_reading(24),
        );
        eprintln!("mesh: 3 {a:.1} N, 6 {b:.1} N, 12 {c:.1} N, 24 {d:.1} N");
        for (n, x) in [(6, b), (12, c)] {
            assert!(
                (x - d).abs() < 1e-4 * 195_000.0,
                "{n} per bay: {} N off",
                x - d
            );
        }
        assert!(
            (a - d).abs() > 5e-4 * 195_000.0,
            "3 per bay: {} N off",
            a - d
        );
    }

    /// A broadband class-6 profile with close sleepers (d = 0.1 m, the per-metre values kept,
    /// the ballast's loss factor 0), linear contact, 40 m/s, each vehicle started in the
    /// frequency–wavenumber engine's steady state: the contact force over 40 m against that
    /// engine's, within 0.5 % of its amplitude for the Alfa Pendular and the freight wagon (whose
    /// 1.5 Hz bounce, at 4 % of critical damping, shows any mismatch of the start for seconds).
    #[test]
    fn close_sleepers_meet_the_continuous_engine_on_a_class_6_profile() {
        let d = 0.1;
        let (track, discrete) = close_sleepers(d);
        let class = crate::unevenness::TrackClass::parse("class", 6).unwrap();
        let profile = Profile::synthetic(class, 2, 0);
        let k: Vec<f64> = profile
            .harmonics
            .iter()
            .map(|h| h.wavenumber_rad_m)
            .collect();
        let s = site(d);
        let xs: Vec<f64> = (0..400).map(|i| -10.0 + 0.1 * i as f64).collect();
        for name in ["freight-wagon", "alfa-pendular"] {
            let vehicle = LoadedVehicle::new(Vehicle::preset(name).unwrap());
            let train = Train::single(vehicle.clone());
            let setup = PassageSetup::new(&track, &vehicle, 40.0, &k, 0.25, false).unwrap();
            let phasors = setup.phasors(&profile).unwrap();
            let start: Vec<Vec<num_complex::Complex64>> = setup
                .harmonics
                .iter()
                .zip(&phasors)
                .map(|(h, c)| h.force.iter().map(|f| c * f).collect())
                .collect();
            let out = linear_coarse_run(&discrete, (&train, 40.0), &profile, &s, &xs, &start);
            for j in 0..setup.axles() {
                let q = setup.static_loads_n[j];
                let (mut amp, mut err): (f64, f64) = (0.0, 0.0);
                for (i, &x) in xs.iter().enumerate() {
                    let c = setup.contact_force(&phasors, j, x) - q;
                    amp = amp.max(c.abs());
                    err = err.max((out.contact_force_n[j][i] - q - c).abs());
                }
                eprintln!("{name} axle {j}: amplitude {amp:.0} N, largest difference {err:.0} N");
                assert!(err < 5e-3 * amp, "{name} axle {j}: {err} N of {amp} N");
            }
        }
    }
}
