//! A long train in chunks (docs/model.md §11 "Numerics", long trains): the window of beam under a
//! whole train and the time it takes to pass both grow with its length, so a run's cost grows
//! with its square. The rail couples vehicles only over a few metres (the static deflection
//! decays as e^{−βx}, β⁻¹ ≈ 1 m), so the train runs as chunks: a core of vehicles about
//! [`CHUNK_CORE_M`] long, with the vehicles within [`CHUNK_GUARD_M`] ahead of it and behind it
//! as guards, each chunk a run of its own over the time its core's outputs need. A chunk gives its
//! core's readings, contact forces and strikes, and the record's samples at which the site sees
//! its core (the train's coordinate at the pair, x − v t, within the core's zone, which ends
//! midway between two cores' nearest axles). The cost is then linear in the train's length, and
//! the chunks run in parallel.

use std::ops::Range;

use num_complex::Complex64 as C;
use rayon::prelude::*;

use super::engine::{Record, Run, RunOutput, Strike};
use crate::InvalidInput;
use crate::flat::Flat;
use crate::site::Rails;
use crate::train::Train;

/// A chunk's core: vehicles are added while its axles span less than this (m).
pub const CHUNK_CORE_M: f64 = 60.0;
/// A vehicle with an axle within this distance of a core's end axle runs with the core as a
/// guard (m).
pub const CHUNK_GUARD_M: f64 = 20.0;

/// One chunk: the vehicles it runs, its core, and the core's zone (lo, hi] of the train's
/// coordinate x − v t (m).
struct Chunk {
    vehicles: Range<usize>,
    core: Range<usize>,
    zone: (f64, f64),
}

/// The chunks of a train, or none when it is one chunk.
fn chunks(train: &Train) -> Vec<Chunk> {
    let axles = train.axle_positions();
    let ranges = train.vehicle_axles();
    let nv = ranges.len();
    let first: Vec<f64> = ranges.iter().map(|r| axles[r.start]).collect();
    let last: Vec<f64> = ranges.iter().map(|r| axles[r.end - 1]).collect();
    let mut cores = Vec::new();
    let mut a = 0;
    while a < nv {
        let mut b = a + 1;
        while b < nv && first[a] - last[b] < CHUNK_CORE_M {
            b += 1;
        }
        cores.push(a..b);
        a = b;
    }
    if cores.len() < 2 {
        return Vec::new();
    }
    let bounds: Vec<f64> = cores
        .windows(2)
        .map(|w| 0.5 * (last[w[0].end - 1] + first[w[1].start]))
        .collect();
    cores
        .iter()
        .enumerate()
        .map(|(k, core)| {
            let ahead = (0..core.start)
                .rev()
                .take_while(|&v| last[v] - first[core.start] <= CHUNK_GUARD_M)
                .last()
                .unwrap_or(core.start);
            let behind = (core.end..nv)
                .take_while(|&v| last[core.end - 1] - first[v] <= CHUNK_GUARD_M)
                .last()
                .map_or(core.end, |v| v + 1);
            Chunk {
                vehicles: ahead..behind,
                core: core.clone(),
                zone: (
                    bounds.get(k).copied().unwrap_or(f64::NEG_INFINITY),
                    if k == 0 { f64::INFINITY } else { bounds[k - 1] },
                ),
            }
        })
        .collect()
}

/// What one chunk's run gives: its first contact in the train, the first record sample it holds,
/// its output, and its flats' indices in the run's list.
struct Part {
    first_contact: usize,
    first_sample: usize,
    out: RunOutput,
    flats: Vec<usize>,
}

impl Run<'_> {
    /// Runs the passage. Errors name the field a caller can change. A long train runs as
    /// overlapping chunks of vehicles (module docs), unless `options.chunks` is off or the
    /// history is kept.
    pub fn run(&self) -> Result<RunOutput, InvalidInput> {
        if self.options.chunks
            && !self.history
            && let Some(out) = run_in_chunks(self)?
        {
            return Ok(out);
        }
        self.run_span(None)
    }
}

/// Runs `run` in chunks, or `None` when its train is one chunk.
fn run_in_chunks(run: &Run) -> Result<Option<RunOutput>, InvalidInput> {
    let list = chunks(run.train);
    if list.is_empty() {
        return Ok(None);
    }
    let parts = list
        .par_iter()
        .map(|c| run_chunk(run, c))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Some(assemble(run, &list, parts)))
}

fn rails(run: &Run) -> usize {
    if run.site.rails == Rails::Both { 2 } else { 1 }
}

fn run_chunk(run: &Run, chunk: &Chunk) -> Result<Part, InvalidInput> {
    let v = run.speed_mps;
    let nr = rails(run);
    let train = run.train;
    let axles = train.axle_positions();
    let ranges = train.vehicle_axles();
    let vs = chunk.vehicles.clone();
    let sub = Train {
        vehicles: train.vehicles[vs.clone()].to_vec(),
        gaps_m: std::iter::once(0.0)
            .chain(train.gaps_m[vs.start + 1..vs.end].iter().copied())
            .collect(),
        direction: train.direction,
    };
    // The chunk's frame: its leading axle, at s0 in the train, at x = 0 at its t = 0, so its
    // time is the train's t + s0/v.
    let s0 = axles[ranges[vs.start].start];
    let shift = s0 / v;
    let first_contact = ranges[vs.start].start * nr;
    let contacts = first_contact..ranges[vs.end - 1].end * nr;
    // The time the core's outputs need (the train's time): its readings and force grid.
    let (s_first, s_last) = (
        axles[ranges[chunk.core.start].start],
        axles[ranges[chunk.core.end - 1].end - 1],
    );
    let xs = run.site.pair_x_m.iter().chain(run.force_x_m);
    let x_lo = xs.clone().copied().fold(f64::INFINITY, f64::min);
    let x_hi = xs.copied().fold(f64::NEG_INFINITY, f64::max);
    let (mut t_lo, mut t_hi) = ((x_lo - s_first) / v, (x_hi - s_last) / v);
    // The record's samples at which the site sees the core.
    let (record, first_sample) = match run.record {
        Some(r) if r.samples > 0 => {
            let last = r.samples - 1;
            let index = |t: f64| (t - r.t0_s) / r.dt_s;
            let lo = if chunk.zone.1.is_finite() {
                index((x_lo - chunk.zone.1) / v)
                    .ceil()
                    .clamp(0.0, last as f64) as usize
            } else {
                0
            };
            let hi = if chunk.zone.0.is_finite() {
                index((x_hi - chunk.zone.0) / v)
                    .floor()
                    .clamp(0.0, last as f64) as usize
            } else {
                last
            };
            let hi = hi.max(lo);
            let t0 = r.t0_s + lo as f64 * r.dt_s;
            t_lo = t_lo.min(t0);
            t_hi = t_hi.max(r.t0_s + hi as f64 * r.dt_s);
            (
                Some(Record {
                    t0_s: t0 + shift,
                    dt_s: r.dt_s,
                    samples: hi - lo + 1,
                }),
                lo,
            )
        }
        _ => (None, 0),
    };
    // The start forces turned to the chunk's time: f e^{−iΩ s0/v} = f e^{−i k s0}.
    let wavenumbers: Vec<f64> = run
        .profile
        .harmonics
        .iter()
        .chain(if nr == 2 {
            run.profile.cross_level.as_slice()
        } else {
            &[]
        })
        .map(|h| h.wavenumber_rad_m)
        .collect();
    let start: Option<Vec<Vec<C>>> = run.start_forces.map(|f| {
        f.iter()
            .zip(&wavenumbers)
            .map(|(row, &k)| {
                let turn = C::from_polar(1.0, -k * s0);
                row[contacts.clone()].iter().map(|z| z * turn).collect()
            })
            .collect()
    });
    let (flats, sub_flats): (Vec<usize>, Vec<(usize, Flat)>) = run
        .flats
        .iter()
        .enumerate()
        .filter(|(_, (c, _))| contacts.contains(c))
        .map(|(i, &(c, f))| (i, (c - first_contact, f)))
        .unzip();
    let out = Run {
        track: run.track,
        train: &sub,
        speed_mps: v,
        profile: run.profile,
        site: run.site,
        record,
        force_x_m: run.force_x_m,
        history: false,
        start_forces: start.as_deref(),
        flats: &sub_flats,
        options: run.options,
    }
    .run_span(Some((t_lo + shift, t_hi + shift)))?;
    Ok(Part {
        first_contact,
        first_sample,
        out,
        flats,
    })
}

/// The whole run's output from its chunks': each core's contacts and strikes, and the record's
/// samples from the chunk whose zone the site sees.
fn assemble(run: &Run, list: &[Chunk], parts: Vec<Part>) -> RunOutput {
    let v = run.speed_mps;
    let nr = rails(run);
    let np = run.site.pairs();
    let ranges = run.train.vehicle_axles();
    let wheel_x: Vec<f64> = run
        .train
        .axle_positions()
        .iter()
        .flat_map(|&s| std::iter::repeat_n(s, nr))
        .collect();
    let nc = wheel_x.len();
    let mut out = RunOutput {
        readings_n: vec![Vec::new(); nc],
        signals_n: match run.record {
            Some(r) => vec![vec![0.0; r.samples]; nr * np],
            None => Vec::new(),
        },
        contact_force_n: vec![Vec::new(); nc],
        force_range_n: vec![(f64::NAN, f64::NAN); nc],
        step_s: f64::INFINITY,
        steps: 0,
        history: None,
        strikes: Vec::new(),
    };
    for (chunk, part) in list.iter().zip(parts) {
        let p = part.out;
        let core = ranges[chunk.core.start].start * nr..ranges[chunk.core.end - 1].end * nr;
        for c in core.clone() {
            let k = c - part.first_contact;
            out.readings_n[c] = p.readings_n[k].clone();
            out.contact_force_n[c] = p.contact_force_n[k].clone();
            out.force_range_n[c] = p.force_range_n[k];
        }
        for s in &p.strikes {
            let contact = s.contact + part.first_contact;
            if core.contains(&contact) {
                out.strikes.push(Strike {
                    flat: part.flats[s.flat],
                    contact,
                    ..*s
                });
            }
        }
        if let Some(r) = run.record {
            for (k, sig) in p.signals_n.iter().enumerate() {
                let xq = run.site.pair_x_m[k % np];
                for (i, &value) in sig.iter().enumerate() {
                    let n = part.first_sample + i;
                    let sigma = xq - v * (r.t0_s + n as f64 * r.dt_s);
                    if chunk.zone.0 < sigma && sigma <= chunk.zone.1 {
                        out.signals_n[k][n] = value;
                    }
                }
            }
        }
        out.step_s = out.step_s.min(p.step_s);
        out.steps += p.steps;
    }
    // In time order: a strike's time is its centre's passage.
    out.strikes.sort_by(|a, b| {
        let t = |s: &Strike| (s.centre_x_m - wheel_x[s.contact]) / v;
        t(a).total_cmp(&t(b))
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::discrete::{DiscreteTrack, EngineOptions};
    use crate::site::{Site, SiteInput};
    use crate::track::TrackInput;
    use crate::train::Direction;
    use crate::unevenness::{Profile, TrackClass};
    use crate::vehicle::{LoadedVehicle, Vehicle};

    /// Twelve freight wagons: four chunks, each core's neighbours within 20 m its guards.
    fn wagons(n: usize) -> Train {
        let w = LoadedVehicle::new(Vehicle::preset("freight-wagon").unwrap());
        Train::new(vec![(w, 5.4); n], Direction::Up).unwrap()
    }

    #[test]
    fn a_long_train_falls_into_cores_with_guards() {
        let t = wagons(12);
        let list = chunks(&t);
        assert!(list.len() >= 3, "{}", list.len());
        // The cores cover the train once, in order; every guard is a neighbour within reach.
        let mut next = 0;
        for c in &list {
            assert_eq!(c.core.start, next);
            next = c.core.end;
            assert!(c.vehicles.start <= c.core.start && c.core.end <= c.vehicles.end);
            assert!(c.vehicles.start < c.core.start || c.core.start == 0);
            assert!(c.zone.0 < c.zone.1);
        }
        assert_eq!(next, 12);
        assert!(chunks(&wagons(3)).is_empty());
    }

    /// The chunked run against the whole one, an 8-wagon train (two chunks) at 40 m/s, Hertz contact, with a
    /// record, on smooth rail and over a class-6 profile. The vehicles start in the
    /// frequency–wavenumber engine's steady state, and its slight mismatch with the track on
    /// sleepers leaves a slow transient (the wagons' bounce, 4 % of critical damping): a chunk's
    /// vehicles start later than the whole train's, so the two differ by that transient, which
    /// is measured as the whole run's own change when it starts 2 s earlier. The chunks stay
    /// within 1.5 times that, and 5e-4 of the axle load, in every reading, contact force and
    /// sample.
    #[test]
    fn a_train_in_chunks_is_the_whole_train() {
        let track = DiscreteTrack::from_input(&TrackInput::default(), 66.7).unwrap();
        let train = wagons(8);
        assert_eq!(chunks(&train).len(), 2);
        let site = Site::from_input(&SiteInput::default()).unwrap();
        let v = 40.0;
        let xs: Vec<f64> = (0..120)
            .map(|i| site.start_m - 10.0 + 0.2 * i as f64)
            .collect();
        let dt = 2e-4;
        let t0 = (site.start_m - 25.0) / v;
        let samples = ((site.end_m - site.start_m + train.span_m() + 50.0) / v / dt) as usize;
        let record = Record {
            t0_s: t0,
            dt_s: dt,
            samples,
        };
        let q = train.axle_loads()[0];
        let worst = |a: &RunOutput, b: &RunOutput| {
            let w = |x: &[Vec<f64>], y: &[Vec<f64>]| {
                x.iter()
                    .flatten()
                    .zip(y.iter().flatten())
                    .map(|(u, v)| (u - v).abs())
                    .fold(0.0, f64::max)
            };
            assert_eq!(a.readings_n.len(), b.readings_n.len());
            [
                w(&a.readings_n, &b.readings_n),
                w(&a.contact_force_n, &b.contact_force_n),
                w(&a.signals_n, &b.signals_n),
            ]
        };
        for class in [None, Some(6)] {
            let profile = match class {
                Some(c) => Profile::synthetic(TrackClass::parse("class", c).unwrap(), 2, 0),
                None => Profile {
                    harmonics: vec![],
                    cross_level: vec![],
                },
            };
            let ks: Vec<f64> = profile
                .harmonics
                .iter()
                .map(|h| h.wavenumber_rad_m)
                .collect();
            let continuous = crate::track::Track::from_input(&TrackInput::default()).unwrap();
            let setup = crate::interaction::PassageSetup::for_train(
                &continuous,
                &train,
                v,
                &ks,
                0.25,
                false,
            )
            .unwrap();
            let phasors = setup.phasors(&profile).unwrap();
            let start: Vec<Vec<C>> = setup
                .harmonics
                .iter()
                .zip(&phasors)
                .map(|(h, c)| h.force.iter().map(|f| c * f).collect())
                .collect();
            let run = |chunks: bool| Run {
                track: &track,
                train: &train,
                speed_mps: v,
                profile: &profile,
                site: &site,
                record: Some(record),
                force_x_m: &xs,
                history: false,
                start_forces: Some(&start),
                flats: &[],
                options: EngineOptions {
                    chunks,
                    ..EngineOptions::default()
                },
            };
            let whole = run(false).run().unwrap();
            let parts = run(true).run().unwrap();
            let [r, f, s] = worst(&whole, &parts);
            eprintln!(
                "class {class:?}: chunks against the whole train: readings {r:.3} N, contact force {f:.3} N, samples {s:.3} N"
            );
            let early = run(false)
                .run_span(Some((t0 - 2.0, t0 + samples as f64 * dt)))
                .unwrap();
            let own = worst(&whole, &early).into_iter().fold(0.0, f64::max);
            eprintln!("  the whole run started 2 s earlier moves by {own:.3} N");
            let bound = (1.5 * own + 1e-5 * q).min(5e-4 * q);
            for d in [r, f, s] {
                assert!(d <= bound, "{d} N against {bound} N");
            }
        }
    }
}
