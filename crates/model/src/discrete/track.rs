//! The discretely supported track (docs/model.md §11 "Track"): the lumped rail beam of both rails
//! on supports every d, and its finite-element mesh over a window of bays.
//!
//! Each support, from the rail down: the rail seats' pads (all rails' seats in parallel), the
//! sleeper's mass, the ballast as one rod element over a bay (stiffness E_b w_b d / h_b, its mass
//! ρ_b w_b h_b d as the rod's consistent mass, its hysteretic loss as a dashpot η_b k_b / ω_ref),
//! then the foundation (k_f d, c_f d) to rigid ground. A layer that is absent is left out of the
//! chain; pads with nothing below stand on rigid ground (fixed sleepers). As d → 0 with the
//! per-metre values kept, this is the continuous track of docs/model.md §1.

use super::banded::Banded;
use crate::InvalidInput;
use crate::track::{Track, TrackInput};

/// One spring–dashpot of a support's chain, with the mass matrix of its element: the consistent
/// mass [m/3, m/6; m/6, m/3] of the ballast rod, zero for pads and the foundation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    pub stiffness_n_per_m: f64,
    pub damping_ns_per_m: f64,
    pub mass_kg: f64,
}

/// The discrete track: the beam per metre and one support's chain.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteTrack {
    /// EI of the beam of all rails (N m²).
    pub bending_stiffness: f64,
    /// Rail mass per metre (kg/m).
    pub rail_mass: f64,
    /// Sleeper spacing d (m).
    pub spacing_m: f64,
    /// From the rail down to the ground; the last link's lower end is the ground.
    pub links: Vec<Link>,
    /// Lumped mass at the lower end of each link but the last (kg): the sleeper below the pads.
    pub node_mass_kg: Vec<f64>,
    /// Mass fixed to the rail at each support (kg): a sleeper with no pad above it.
    pub rail_seat_mass_kg: f64,
}

/// The frequency at which the ballast's hysteretic loss is represented by a dashpot when none is
/// given: the sleeper-passing frequency v/d of the run, the excitation this engine exists for
/// (docs/model.md §11 "Track").
pub fn sleeper_passing_hz(speed_mps: f64, spacing_m: f64) -> f64 {
    speed_mps / spacing_m
}

impl DiscreteTrack {
    /// The discrete form of a user's track (validated as the continuous one is), the ballast's
    /// loss as a dashpot at `loss_hz`.
    pub fn from_input(input: &TrackInput, loss_hz: f64) -> Result<Self, InvalidInput> {
        let track = Track::from_input(input)?;
        Ok(Self::from_track(&track, input.sleeper_spacing_m, loss_hz))
    }

    /// The discrete form of a distributed track with sleepers every `d`.
    pub fn from_track(track: &Track, d: f64, loss_hz: f64) -> Self {
        let mut links = Vec::new();
        let mut node_mass_kg = Vec::new();
        let sleeper = track.sleeper_mass.map(|m| m * d).unwrap_or(0.0);
        let mut rail_seat_mass_kg = 0.0;
        match track.railpad {
            Some((k, c)) => {
                links.push(Link {
                    stiffness_n_per_m: k * d,
                    damping_ns_per_m: c * d,
                    mass_kg: 0.0,
                });
                node_mass_kg.push(sleeper);
            }
            None => rail_seat_mass_kg = sleeper,
        }
        if let Some(b) = track.ballast {
            let k = b.static_stiffness() * d;
            let omega = 2.0 * std::f64::consts::PI * loss_hz.max(1e-6);
            links.push(Link {
                stiffness_n_per_m: k,
                damping_ns_per_m: b.loss_factor * k / omega,
                mass_kg: b.density_kg_m3 * b.width_m * b.height_m * d,
            });
            node_mass_kg.push(0.0);
        }
        if let Some((kf, cf)) = track.foundation {
            links.push(Link {
                stiffness_n_per_m: kf * d,
                damping_ns_per_m: cf * d,
                mass_kg: 0.0,
            });
        }
        // The last link stands on the ground: no unknown below it.
        if !node_mass_kg.is_empty() && node_mass_kg.len() == links.len() {
            node_mass_kg.pop();
        }
        Self {
            bending_stiffness: track.bending_stiffness,
            rail_mass: track.rail_mass,
            spacing_m: d,
            links,
            node_mass_kg,
            rail_seat_mass_kg,
        }
    }

    /// The support's static stiffness: its links in series (N/m).
    pub fn support_stiffness(&self) -> f64 {
        1.0 / self
            .links
            .iter()
            .map(|l| 1.0 / l.stiffness_n_per_m)
            .sum::<f64>()
    }

    /// The unknowns of a support below the rail (one per link but the last).
    pub fn support_dofs(&self) -> usize {
        self.links.len() - 1
    }
}

/// Element matrices of a Hermite beam element of length h: stiffness and consistent mass, for the
/// unknowns (w₁, θ₁, w₂, θ₂).
fn beam_element(ei: f64, m: f64, h: f64) -> ([[f64; 4]; 4], [[f64; 4]; 4]) {
    let k = ei / h.powi(3);
    let ke = [
        [12.0 * k, 6.0 * h * k, -12.0 * k, 6.0 * h * k],
        [6.0 * h * k, 4.0 * h * h * k, -6.0 * h * k, 2.0 * h * h * k],
        [-12.0 * k, -6.0 * h * k, 12.0 * k, -6.0 * h * k],
        [6.0 * h * k, 2.0 * h * h * k, -6.0 * h * k, 4.0 * h * h * k],
    ];
    let c = m * h / 420.0;
    let me = [
        [156.0 * c, 22.0 * h * c, 54.0 * c, -13.0 * h * c],
        [
            22.0 * h * c,
            4.0 * h * h * c,
            13.0 * h * c,
            -3.0 * h * h * c,
        ],
        [54.0 * c, 13.0 * h * c, 156.0 * c, -22.0 * h * c],
        [
            -13.0 * h * c,
            -3.0 * h * h * c,
            -22.0 * h * c,
            4.0 * h * h * c,
        ],
    ];
    (ke, me)
}

/// Hermite shape functions at ξ ∈ [0, 1] of an element of length h, and their second derivative
/// in x: w(x) = Σ Nₐ uₐ over (w₁, θ₁, w₂, θ₂).
pub fn shape(xi: f64, h: f64) -> [f64; 4] {
    let (x2, x3) = (xi * xi, xi * xi * xi);
    [
        1.0 - 3.0 * x2 + 2.0 * x3,
        h * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        h * (x3 - x2),
    ]
}

/// The mesh of a window of `bays` bays of the discrete track (and the sleeper closing the last),
/// `per_bay` beam elements each. Unknowns, bay after bay: the sleeper node's (w, θ), its
/// support's unknowns, then the (w, θ) of the bay's other nodes; so the matrices are the same
/// for every window position and shifting the window by a bay shifts its unknowns.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    pub track: DiscreteTrack,
    pub bays: usize,
    pub per_bay: usize,
    /// Element length d / per_bay (m).
    pub h: f64,
    /// Unknowns per bay.
    pub bay_dofs: usize,
    pub dofs: usize,
}

/// Matrices of a mesh: mass, damping and stiffness.
#[derive(Debug, Clone, PartialEq)]
pub struct Matrices {
    pub mass: Banded,
    pub damping: Banded,
    pub stiffness: Banded,
}

impl Mesh {
    pub fn new(track: DiscreteTrack, bays: usize, per_bay: usize) -> Self {
        let ns = track.support_dofs();
        let bay_dofs = 2 * per_bay + ns;
        let h = track.spacing_m / per_bay as f64;
        Self {
            dofs: bays * bay_dofs + 2 + ns,
            track,
            bays,
            per_bay,
            h,
            bay_dofs,
        }
    }

    /// Beam nodes in the window: `bays · per_bay + 1`.
    pub fn nodes(&self) -> usize {
        self.bays * self.per_bay + 1
    }

    /// The first unknown (w) of beam node g; θ follows it.
    pub fn node_dof(&self, g: usize) -> usize {
        let (b, o) = (g / self.per_bay, g % self.per_bay);
        if o == 0 {
            b * self.bay_dofs
        } else {
            b * self.bay_dofs + 2 + self.track.support_dofs() + 2 * (o - 1)
        }
    }

    /// The unknowns of the support under sleeper b (b = 0..=bays).
    pub fn support_dof(&self, b: usize, level: usize) -> usize {
        b * self.bay_dofs + 2 + level
    }

    /// The half-bandwidth of the matrices.
    pub fn half_bandwidth(&self) -> usize {
        // An element from the sleeper node to the next spans the support's unknowns.
        3 + self.track.support_dofs()
    }

    pub fn matrices(&self) -> Matrices {
        let (n, p) = (self.dofs, self.half_bandwidth());
        let mut m = Banded::zeros(n, p);
        let mut c = Banded::zeros(n, p);
        let mut k = Banded::zeros(n, p);
        let t = &self.track;
        let (ke, me) = beam_element(t.bending_stiffness, t.rail_mass, self.h);
        for e in 0..self.nodes() - 1 {
            let (a, b) = (self.node_dof(e), self.node_dof(e + 1));
            let dof = [a, a + 1, b, b + 1];
            for i in 0..4 {
                for j in 0..4 {
                    // Each symmetric pair once: the band stores one entry for (i, j) and (j, i).
                    if i >= j {
                        k.add(dof[i], dof[j], ke[i][j]);
                        m.add(dof[i], dof[j], me[i][j]);
                    }
                }
            }
        }
        for s in 0..=self.bays {
            let rail = self.node_dof(s * self.per_bay);
            m.add(rail, rail, t.rail_seat_mass_kg);
            let mut upper = Some(rail);
            for (level, link) in t.links.iter().enumerate() {
                let lower = (level < t.support_dofs()).then(|| self.support_dof(s, level));
                link_into(&mut [&mut k, &mut c, &mut m], link, upper, lower);
                if let Some(l) = lower {
                    m.add(l, l, t.node_mass_kg[level]);
                }
                upper = lower;
            }
        }
        Matrices {
            mass: m,
            damping: c,
            stiffness: k,
        }
    }
}

/// Adds a link between unknowns `upper` and `lower` (`None`: the ground) to the stiffness,
/// damping and mass matrices.
fn link_into(
    [k, c, m]: &mut [&mut Banded; 3],
    link: &Link,
    upper: Option<usize>,
    lower: Option<usize>,
) {
    let ends = [upper, lower];
    let (ms, mc) = (link.mass_kg / 3.0, link.mass_kg / 6.0);
    for (i, a) in ends.iter().enumerate() {
        let Some(a) = *a else { continue };
        k.add(a, a, link.stiffness_n_per_m);
        c.add(a, a, link.damping_ns_per_m);
        m.add(a, a, ms);
        if i == 0
            && let Some(b) = lower
        {
            k.add(a, b, -link.stiffness_n_per_m);
            c.add(a, b, -link.damping_ns_per_m);
            m.add(a, b, mc);
        }
    }
}
