//! Which part of a wheel's tread a layout sees strike (docs/studies.md "Tread coverage"): a flat
//! strikes the rail once every 2πR of travel, and a strike is seen only when it lands in a pair's
//! window (docs/model.md §12 "The reach and the tread covered"). A layout's coverage is the
//! estimate's own `tread_covered`, [`covered_fraction`] of [`seen_windows`]; the layout that sees
//! every strike is the fewest pairs, then the shortest extent, whose windows taken modulo 2πR
//! cover the whole circumference.
//!
//! The search is exact: every pair's window has the same length w (2 [`SEEN_HALF_WIDTH`] g), and a
//! set of arcs of a circle covers it only if, cut at the end of any one of its arcs, the rest
//! covers the interval that remains. So for every candidate crib taken as the first arc, the
//! fewest further arcs that cover the rest is found greedily (from the covered end, the arc
//! starting at or before it that reaches farthest: optimal for covering an interval), and the
//! fewest over all first arcs is the minimum. Shifting a layout by whole cribs turns every window
//! by the same angle, so the shortest extent with the minimum is the shortest run of candidate
//! cribs 0 … n − 1 that holds one; the layout is then written from crib 0.

use crate::flats::detect::{SEEN_HALF_WIDTH, covered_fraction, seen_windows};

/// Two windows overlap by at least this (m) to count as joined in the search, so that the layout
/// it names covers the circumference with no gap that rounding could open.
const JOIN_M: f64 = 1e-9;

/// The length of the wheel's circumference its strikes repeat over (m).
pub fn circumference_m(wheel_radius_m: f64) -> f64 {
    2.0 * std::f64::consts::PI * wheel_radius_m
}

/// The length of a pair's window where a strike is seen, for the gap `gap_m` (m).
pub fn window_m(gap_m: f64) -> f64 {
    2.0 * SEEN_HALF_WIDTH * gap_m
}

/// The fraction of a wheel's circumference whose strike lands in a window of the pairs at
/// `positions_m` (pair centres, m) of gap `gap_m`: what an estimate at that layout reports as an
/// axle's `tread_covered`.
pub fn tread_covered(positions_m: &[f64], gap_m: f64, wheel_radius_m: f64) -> f64 {
    covered_fraction(
        &seen_windows(positions_m.iter().map(|&x| (x, gap_m))),
        circumference_m(wheel_radius_m),
    )
}

/// ⌈2πR / w⌉: no layout of fewer pairs sees every strike.
pub fn lower_bound_pairs(gap_m: f64, wheel_radius_m: f64) -> u32 {
    let n = (circumference_m(wheel_radius_m) / window_m(gap_m)).ceil();
    if n.is_finite() && n >= 1.0 {
        n.min(f64::from(u32::MAX)) as u32
    } else {
        1
    }
}

/// The cribs (from 0, increasing) of the fewest pairs, then the shortest extent, among cribs
/// 0 … `max_cribs` − 1 of sleeper spacing `spacing_m`, whose windows of gap `gap_m` see every
/// strike of a wheel of radius `wheel_radius_m`; `None` when even every candidate crib leaves a
/// part of the circumference unseen.
pub fn every_strike_cribs(
    spacing_m: f64,
    gap_m: f64,
    wheel_radius_m: f64,
    max_cribs: u32,
) -> Option<Vec<u32>> {
    let c = circumference_m(wheel_radius_m);
    let w = window_m(gap_m);
    if !(c.is_finite() && c > 0.0 && w.is_finite() && w > 0.0 && spacing_m.is_finite()) {
        return None;
    }
    if w >= c + JOIN_M {
        return Some(vec![0]);
    }
    let fewest = min_cover(spacing_m, w, c, max_cribs)?.len();
    // The shortest run 0 … n − 1 of candidate cribs that holds a cover of that many pairs.
    (1..=max_cribs).find_map(|n| {
        let cover = min_cover(spacing_m, w, c, n).filter(|k| k.len() == fewest)?;
        let first = cover.first().copied().unwrap_or(0);
        Some(cover.iter().map(|k| k - first).collect())
    })
}

/// The fewest cribs among 0 … n − 1 (increasing) whose windows cover the circumference `c`, each
/// window `w` long and centred on its crib's centre (the site's start does not matter: it turns
/// every window alike); `None` when those cribs cannot.
fn min_cover(spacing_m: f64, w: f64, c: f64, n: u32) -> Option<Vec<u32>> {
    // Each crib's window start on the circumference, in increasing order.
    let mut arcs: Vec<(f64, u32)> = (0..n)
        .map(|k| {
            (
                ((f64::from(k) + 0.5) * spacing_m - 0.5 * w).rem_euclid(c),
                k,
            )
        })
        .collect();
    arcs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut best: Option<Vec<u32>> = None;
    for first in 0..arcs.len() {
        let (a0, k0) = arcs[first];
        // The others' starts unrolled after the first's, in order.
        let rest = (1..arcs.len()).map(|i| {
            let (a, k) = arcs[(first + i) % arcs.len()];
            (if a < a0 { a + c } else { a }, k)
        });
        let (end_goal, mut end) = (a0 + c, a0 + w);
        let mut chosen = vec![k0];
        // The farthest-reaching arc that starts within the covered part, not yet taken.
        let mut reach: Option<(f64, u32)> = None;
        let mut rest = rest.peekable();
        while end < end_goal {
            while let Some(&(a, k)) = rest.peek() {
                if a > end - JOIN_M {
                    break;
                }
                if reach.is_none_or(|(r, _)| a + w > r) {
                    reach = Some((a + w, k));
                }
                rest.next();
            }
            match reach.take() {
                Some((r, k)) if r > end => {
                    chosen.push(k);
                    end = r;
                }
                _ => break,
            }
            if best.as_ref().is_some_and(|b| chosen.len() >= b.len()) && end < end_goal {
                break;
            }
        }
        if end >= end_goal && best.as_ref().is_none_or(|b| chosen.len() < b.len()) {
            chosen.sort_unstable();
            best = Some(chosen);
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: f64 = railwim_model::flat::DEFAULT_WHEEL_RADIUS_M;

    #[test]
    fn six_consecutive_pairs_see_what_the_hand_computation_gives() {
        // Pairs at 0.6 m, gap 0.25 m: windows of 0.2 m; the six windows span 3.2 m, more than
        // 2πR = 2.890 m, so the first and last overlap by 0.2 − (3.0 − 2πR) = 0.0903 m.
        let c = 2.0 * std::f64::consts::PI * R;
        let positions: Vec<f64> = (0..6).map(|k| 25.3 + 0.6 * f64::from(k)).collect();
        let hand = (6.0 * 0.2 - (0.2 - (3.0 - c))) / c;
        assert!((hand - 0.384).abs() < 5e-4, "{hand}");
        assert!((tread_covered(&positions, 0.25, R) - hand).abs() < 1e-12);
        // Four pairs do not reach around: 4 · 0.2 / 2πR.
        assert!((tread_covered(&positions[..4], 0.25, R) - 0.8 / c).abs() < 1e-12);
        assert_eq!(lower_bound_pairs(0.25, R), 15);
    }

    #[test]
    fn the_layout_named_sees_every_strike_with_the_fewest_pairs() {
        for (spacing, gap, cribs) in [(0.6, 0.25, 200), (0.6, 0.25, 100), (0.65, 0.2, 200)] {
            let found = every_strike_cribs(spacing, gap, R, cribs).expect("a cover");
            let positions: Vec<f64> = found
                .iter()
                .map(|&k| 25.0 + (f64::from(k) + 0.5) * spacing)
                .collect();
            let got = tread_covered(&positions, gap, R);
            assert!(1.0 - got < 1e-12, "{spacing} {gap}: {got} with {found:?}");
            assert_eq!(found[0], 0);
            assert!(found.windows(2).all(|p| p[0] < p[1]) && *found.last().unwrap() < cribs);
            assert!(found.len() as u32 >= lower_bound_pairs(gap, R));
            // Leaving out any one pair leaves part of the tread unseen: none is spare …
            for skip in 0..found.len() {
                let fewer: Vec<f64> = positions
                    .iter()
                    .enumerate()
                    .filter(|&(i, _)| i != skip)
                    .map(|(_, &x)| x)
                    .collect();
                assert!(tread_covered(&fewer, gap, R) < 1.0 - 1e-6);
            }
            // … and no layout of one pair fewer covers within the candidate cribs: the exact
            // search's count against a brute force over every layout of its run's cribs.
            let run = found.last().unwrap() + 1;
            assert_eq!(
                min_cover(spacing, window_m(gap), circumference_m(R), run).map(|c| c.len()),
                Some(found.len())
            );
            assert!(
                min_cover(spacing, window_m(gap), circumference_m(R), run - 1)
                    .is_none_or(|c| c.len() > found.len())
            );
        }
    }

    #[test]
    fn the_exact_search_agrees_with_a_brute_force_on_few_cribs() {
        // Twelve cribs at 0.6 m and windows of 0.8 m on a 2.89 m circumference: every subset.
        let (w, c, n) = (0.8, circumference_m(R), 12u32);
        let fewest = (1u32..1 << n)
            .filter(|m| {
                let pos: Vec<f64> = (0..n)
                    .filter(|k| m & (1 << k) != 0)
                    .map(|k| (f64::from(k) + 0.5) * 0.6)
                    .collect();
                tread_covered(&pos, w / (2.0 * SEEN_HALF_WIDTH), R) >= 1.0 - 1e-12
            })
            .map(u32::count_ones)
            .min();
        let found = min_cover(0.6, w, c, n).map(|k| k.len() as u32);
        assert_eq!(found, fewest);
        // ⌈2.89 / 0.8⌉ = 4 is only a bound: no four crib centres 0.6 m apart mod 2πR are spaced
        // evenly enough to join up.
        assert_eq!(fewest, Some(5));
        // Too few cribs: the windows of three cribs cannot reach around.
        assert_eq!(min_cover(0.6, w, c, 3), None);
        assert_eq!(every_strike_cribs(0.6, 0.25, R, 3), None);
    }
}
