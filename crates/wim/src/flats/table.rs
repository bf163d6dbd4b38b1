//! The flat table (docs/model.md §12 "The table"): the peak contact force of a flat's strike as
//! the time-domain engine computes it, over the flat's length and shape, the speed, the axle's
//! static load and its unsprung mass. An estimate reads a flat's length from a peak through it
//! (no engine run per estimate); `cargo run --release --example flat_table` regenerates it.

use std::sync::OnceLock;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use railwim_model::InvalidInput;
use railwim_model::discrete::engine::Run;
use railwim_model::discrete::track::sleeper_passing_hz;
use railwim_model::discrete::{DiscreteTrack, EngineOptions};
use railwim_model::flat::{DEFAULT_WHEEL_RADIUS_M, Flat, FlatShape};
use railwim_model::site::{Site, SiteInput};
use railwim_model::track::{Track, TrackInput};
use railwim_model::train::Train;
use railwim_model::unevenness::Profile;
use railwim_model::vehicle::{LoadedVehicle, Vehicle};

/// The grid the repository's table is computed on.
pub const TABLE_SPEEDS_MPS: [f64; 5] = [5.0, 10.0, 20.0, 30.0, 40.0];
pub const TABLE_LOADS_N: [f64; 3] = [80_000.0, 160_000.0, 240_000.0];
pub const TABLE_MASSES_KG: [f64; 2] = [1200.0, 1800.0];
pub const TABLE_LENGTHS_M: [f64; 7] = [0.01, 0.02, 0.03, 0.04, 0.06, 0.08, 0.1];

/// One cell: the strikes' peak contact force (N) over the run, their mean and range (a strike's
/// peak depends on where it falls between the sleepers).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    pub mean_n: f64,
    pub min_n: f64,
    pub max_n: f64,
}

/// The table: `cells[shape][mass][load][speed][length]`, shapes rounded then sharp, on the
/// default track with sleepers at 0.6 m, smooth rail, one wheelset (the moving mass) of the
/// default wheel radius.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlatTable {
    pub wheel_radius_m: f64,
    pub speeds_mps: Vec<f64>,
    pub loads_n: Vec<f64>,
    pub masses_kg: Vec<f64>,
    pub lengths_m: Vec<f64>,
    pub cells: Vec<Vec<Vec<Vec<Vec<Cell>>>>>,
    /// What a pair's reading says of a strike's peak, per speed of the grid: the range of the
    /// true peak over the peak read, over the seen strikes of the engine's passages
    /// (docs/model.md §12 "The peak's interval"); empty only while the table is computed.
    #[serde(default)]
    pub reading: Vec<ReadingBand>,
}

/// The ratios of the true contact-force peak to the peak a pair read, over a set of seen strikes:
/// how many, and the central part of them that the peak's interval stands for.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RatioRange {
    /// How many seen strikes the range is over.
    pub strikes: usize,
    pub min: f64,
    pub max: f64,
}

impl RatioRange {
    /// The range of `ratios` (`strikes` 0, min 1, max 1 when there are none).
    pub fn of(ratios: &[f64]) -> Self {
        Self::central(ratios, 1.0)
    }

    /// The central `coverage` of `ratios`: from their (1 − coverage)/2 to their (1 + coverage)/2
    /// quantile (linear between order statistics); `coverage` 1 is their whole range.
    pub fn central(ratios: &[f64], coverage: f64) -> Self {
        if ratios.is_empty() {
            return Self {
                strikes: 0,
                min: 1.0,
                max: 1.0,
            };
        }
        let mut r = ratios.to_vec();
        r.sort_by(f64::total_cmp);
        let q = |p: f64| {
            let at = p.clamp(0.0, 1.0) * (r.len() - 1) as f64;
            let (i, f) = (at.floor() as usize, at.fract());
            r[i] + f * (r[(i + 1).min(r.len() - 1)] - r[i])
        };
        Self {
            strikes: r.len(),
            min: q(0.5 * (1.0 - coverage)),
            max: q(0.5 * (1.0 + coverage)),
        }
    }

    fn union(self, o: Self) -> Self {
        match (self.strikes, o.strikes) {
            (0, _) => o,
            (_, 0) => self,
            _ => Self {
                strikes: self.strikes + o.strikes,
                min: self.min.min(o.min),
                max: self.max.max(o.max),
            },
        }
    }
}

/// One speed's reading ratios: strikes whose largest sample lay inside a pair's window, and
/// strikes read on their flank (the largest sample at the window's edge).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReadingBand {
    pub speed_mps: f64,
    pub inside: RatioRange,
    pub flank: RatioRange,
}

/// A reading range needs this many strikes before it stands for its speed alone; fewer, and the
/// range over every speed of the table stands for it.
pub const MIN_BAND_STRIKES: usize = 8;

/// The shapes in the table's order.
pub const SHAPES: [FlatShape; 2] = [FlatShape::Rounded, FlatShape::Sharp];

/// The strikes of one flat on one wheelset (unsprung mass `mass_kg`, static load `load_n`) at
/// `speed_mps` over the default track on sleepers, smooth rail: every strike's peak (N) and the
/// contact point's position past the flat's centre at the peak (m).
pub fn strikes(
    shape: FlatShape,
    length_m: f64,
    speed_mps: f64,
    load_n: f64,
    mass_kg: f64,
) -> Result<Vec<(f64, f64)>, InvalidInput> {
    let input = TrackInput::default();
    let track = Track::from_input(&input)?;
    let site = Site::from_input(&SiteInput::default())?;
    let discrete = DiscreteTrack::from_track(
        &track,
        input.sleeper_spacing_m,
        sleeper_passing_hz(speed_mps, input.sleeper_spacing_m),
    );
    let train = Train::single(LoadedVehicle::new(Vehicle::moving_mass(mass_kg, load_n)?));
    // Centred on the site's first pair; the run covers the site and 3 m either side: four or
    // five strikes, at different places between the sleepers.
    let flat = Flat::new(length_m, DEFAULT_WHEEL_RADIUS_M, shape, site.pair_x_m[0])?;
    let xs = [site.start_m - 3.0, site.end_m + 3.0];
    let out = Run {
        track: &discrete,
        train: &train,
        speed_mps,
        profile: &Profile {
            harmonics: Vec::new(),
            cross_level: Vec::new(),
        },
        site: &site,
        record: None,
        force_x_m: &xs,
        history: false,
        start_forces: None,
        flats: &[(0, flat)],
        options: EngineOptions::default(),
    }
    .run()?;
    Ok(out
        .strikes
        .iter()
        .map(|s| (s.peak_n, s.x_m - s.centre_x_m))
        .collect())
}

impl FlatTable {
    /// The table computed by the engine on the grid given (in parallel over the cells).
    pub fn compute(
        speeds_mps: &[f64],
        loads_n: &[f64],
        masses_kg: &[f64],
        lengths_m: &[f64],
    ) -> Result<Self, InvalidInput> {
        let mut jobs = Vec::new();
        for s in 0..SHAPES.len() {
            for m in 0..masses_kg.len() {
                for q in 0..loads_n.len() {
                    for v in 0..speeds_mps.len() {
                        for l in 0..lengths_m.len() {
                            jobs.push((s, m, q, v, l));
                        }
                    }
                }
            }
        }
        let cells: Vec<Cell> = jobs
            .par_iter()
            .map(|&(s, m, q, v, l)| {
                let peaks = strikes(
                    SHAPES[s],
                    lengths_m[l],
                    speeds_mps[v],
                    loads_n[q],
                    masses_kg[m],
                )?;
                if peaks.is_empty() {
                    return Err(InvalidInput::new("flats", "the run saw no strike"));
                }
                let p: Vec<f64> = peaks.iter().map(|&(p, _)| p).collect();
                Ok(Cell {
                    mean_n: p.iter().sum::<f64>() / p.len() as f64,
                    min_n: p.iter().copied().fold(f64::INFINITY, f64::min),
                    max_n: p.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                })
            })
            .collect::<Result<_, _>>()?;
        let mut it = cells.into_iter();
        let mut nest = || -> Vec<Vec<Vec<Vec<Cell>>>> {
            (0..masses_kg.len())
                .map(|_| {
                    (0..loads_n.len())
                        .map(|_| {
                            (0..speeds_mps.len())
                                .map(|_| it.by_ref().take(lengths_m.len()).collect())
                                .collect()
                        })
                        .collect()
                })
                .collect()
        };
        let cells = vec![nest(), nest()];
        Ok(Self {
            wheel_radius_m: DEFAULT_WHEEL_RADIUS_M,
            speeds_mps: speeds_mps.to_vec(),
            loads_n: loads_n.to_vec(),
            masses_kg: masses_kg.to_vec(),
            lengths_m: lengths_m.to_vec(),
            cells,
            reading: Vec::new(),
        })
    }

    /// The range (lo, hi) of true peak over read peak for a strike read at `speed_mps`, inside
    /// its window or on its flank: the union of the two bands either side of the speed (clamped
    /// to the grid), or, where they hold fewer than [`MIN_BAND_STRIKES`] strikes, the union over
    /// every speed (and over both kinds if that is still too few). (1, 1) only for a table whose
    /// reading bands are not computed yet.
    pub fn reading_ratio(&self, speed_mps: f64, flank: bool) -> (f64, f64) {
        let pick = |b: &ReadingBand| if flank { b.flank } else { b.inside };
        let speeds: Vec<f64> = self.reading.iter().map(|b| b.speed_mps).collect();
        if speeds.is_empty() {
            return (1.0, 1.0);
        }
        let (i, w) = bracket(&speeds, speed_mps);
        let mut r = pick(&self.reading[i]);
        if w > 0.0
            && let Some(b) = self.reading.get(i + 1)
        {
            r = r.union(pick(b));
        }
        if r.strikes < MIN_BAND_STRIKES {
            r = self
                .reading
                .iter()
                .map(pick)
                .fold(RatioRange::of(&[]), RatioRange::union);
        }
        if r.strikes < MIN_BAND_STRIKES {
            r = self
                .reading
                .iter()
                .map(|b| b.inside.union(b.flank))
                .fold(RatioRange::of(&[]), RatioRange::union);
        }
        (r.min, r.max)
    }

    /// The repository's table (`flat_table.json` beside this file).
    pub fn stored() -> &'static FlatTable {
        static TABLE: OnceLock<FlatTable> = OnceLock::new();
        TABLE.get_or_init(|| {
            serde_json::from_str(include_str!("flat_table.json"))
                .expect("the repository's flat table is valid JSON of this shape")
        })
    }

    /// The peak (mean, min, max over the strikes, N) of a flat of `length_m` and `shape`,
    /// interpolated linearly in speed, load, mass and length (clamped to the grid).
    pub fn peak(
        &self,
        shape: FlatShape,
        length_m: f64,
        speed_mps: f64,
        load_n: f64,
        mass_kg: f64,
    ) -> Cell {
        let s = SHAPES.iter().position(|&x| x == shape).unwrap_or(0);
        let (mi, mw) = bracket(&self.masses_kg, mass_kg);
        let (qi, qw) = bracket(&self.loads_n, load_n);
        let (vi, vw) = bracket(&self.speeds_mps, speed_mps);
        let (li, lw) = bracket(&self.lengths_m, length_m);
        let mut out = Cell {
            mean_n: 0.0,
            min_n: 0.0,
            max_n: 0.0,
        };
        for (a, wa) in [(mi, 1.0 - mw), (mi + 1, mw)] {
            for (b, wb) in [(qi, 1.0 - qw), (qi + 1, qw)] {
                for (c, wc) in [(vi, 1.0 - vw), (vi + 1, vw)] {
                    for (d, wd) in [(li, 1.0 - lw), (li + 1, lw)] {
                        let w = wa * wb * wc * wd;
                        if w == 0.0 {
                            continue;
                        }
                        let cell = self.cells[s][a][b][c][d];
                        out.mean_n += w * cell.mean_n;
                        out.min_n += w * cell.min_n;
                        out.max_n += w * cell.max_n;
                    }
                }
            }
        }
        out
    }

    /// The lengths (m) on a 1 mm grid over the table's range, each with its peak cell.
    fn curve(
        &self,
        shape: FlatShape,
        speed_mps: f64,
        load_n: f64,
        mass_kg: f64,
    ) -> Vec<(f64, Cell)> {
        let (lo, hi) = (self.lengths_m[0], self.lengths_m[self.lengths_m.len() - 1]);
        let n = ((hi - lo) / 1e-3).round() as usize;
        (0..=n)
            .map(|i| {
                let l = lo + (hi - lo) * i as f64 / n.max(1) as f64;
                (l, self.peak(shape, l, speed_mps, load_n, mass_kg))
            })
            .collect()
    }

    /// The shortest flat length (m) of `shape` whose mean peak reaches `peak_n` at this speed,
    /// load and mass (the peak need not rise with the length: at low speed a long flat is
    /// followed, not struck); `None` outside the peaks of the table's lengths.
    pub fn length(
        &self,
        shape: FlatShape,
        peak_n: f64,
        speed_mps: f64,
        load_n: f64,
        mass_kg: f64,
    ) -> Option<f64> {
        let c = self.curve(shape, speed_mps, load_n, mass_kg);
        if peak_n < c[0].1.mean_n {
            return None;
        }
        c.windows(2).find_map(|w| {
            let ((l0, a), (l1, b)) = (w[0], w[1]);
            (peak_n >= a.mean_n.min(b.mean_n) && peak_n <= a.mean_n.max(b.mean_n)).then(|| {
                let d = b.mean_n - a.mean_n;
                if d == 0.0 {
                    l0
                } else {
                    l0 + (l1 - l0) * (peak_n - a.mean_n) / d
                }
            })
        })
    }

    /// The range of flat lengths (m) of `shape` whose strikes' peaks (their spread between the
    /// sleepers) meet the peak interval [lo_n, hi_n]; it starts at 0 when the interval reaches
    /// below the table's shortest flat (a shorter flat, or none, may strike so). `None`: no
    /// length of the table's range.
    pub fn length_range(
        &self,
        shape: FlatShape,
        (lo_n, hi_n): (f64, f64),
        speed_mps: f64,
        load_n: f64,
        mass_kg: f64,
    ) -> Option<(f64, f64)> {
        let c = self.curve(shape, speed_mps, load_n, mass_kg);
        let hits: Vec<f64> = c
            .iter()
            .filter(|(_, cell)| cell.min_n <= hi_n && cell.max_n >= lo_n)
            .map(|&(l, _)| l)
            .collect();
        let below = lo_n < c[0].1.min_n;
        let first = if below {
            Some(0.0)
        } else {
            hits.first().copied()
        }?;
        let last = hits.last().copied().unwrap_or(c[0].0);
        Some((first, last))
    }
}

/// The index i and weight w of `x` between `grid[i]` and `grid[i + 1]` (clamped to the grid).
fn bracket(grid: &[f64], x: f64) -> (usize, f64) {
    if grid.len() < 2 || x <= grid[0] {
        return (0, 0.0);
    }
    let last = grid.len() - 1;
    if x >= grid[last] {
        return (last - 1, 1.0);
    }
    let i = grid.windows(2).position(|w| x <= w[1]).unwrap_or(last - 1);
    (i, (x - grid[i]) / (grid[i + 1] - grid[i]))
}
