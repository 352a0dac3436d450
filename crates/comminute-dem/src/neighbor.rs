//! Broad phase: a Verlet pair list with a skin, built from a uniform cell grid (cost linear in
//! the number of particles), rebuilt when any particle has moved more than half the skin.
//!
//! Pairs are kept sorted by `(i, j)`, `i < j`, so that contact histories can be carried across
//! rebuilds by a linear merge and every loop over pairs runs in the same order on every run.

use glam::DVec3;

use crate::error::{DemError, Result};

/// A candidate pair `(i, j)`, `i < j`.
pub type Pair = (u32, u32);

/// The most pairs a neighbour list may hold: 4 Mi pairs, about 0.8 GB with the state the world
/// keeps per listed pair (the pair, its 176-byte contact, its flags and periodic shift, about
/// 200 bytes). Spheres that do not overlap have at most a few tens of neighbours each within the
/// skin (a lab mill of 467 balls lists about 3,000 pairs; 100,000 particles about a million):
/// a list beyond this means particles packed far more densely than spheres can be (progeny
/// placed inside their parent) or fines among particles so large that the skin (0.2 of the
/// largest radius) reaches thousands of them. The cell grid itself is bounded by the particle
/// count (at most `8 n + 27` cells).
pub const MAX_PAIRS: usize = 1 << 22;

/// Builds the sorted list of pairs whose surfaces are closer than `skin` (m).
///
/// Cell lists whose cell size follows the **typical** particle, not the largest: the cell edge
/// is `2 r_med + skin` (`r_med` the median radius, enlarged if the grid would have more than
/// eight cells per particle). Each pair is found by its larger member (ties by index), which
/// searches the cells within `2 r_i + skin` of its own; so with balls among fine progeny (size
/// ratios of 10 and more) the fines search their neighbouring cells only and the cost stays
/// linear in the particle count, and with one size it is the classic 27-cell search.
///
/// Fails, without allocating further, when the list would hold more than [`MAX_PAIRS`] pairs.
pub fn build_pairs(pos: &[DVec3], radius: &[f64], skin: f64, out: &mut Vec<Pair>) -> Result<()> {
    build_pairs_periodic(pos, radius, skin, None, out)
}

/// [`build_pairs`] with, when `period_y` is `Some(L)`, a domain periodic along y with period
/// `L` (the slice `0 <= y < L` of a long mill): pairs are found through the boundary too and
/// their distance is that of the nearest image ([`periodic_shift`]). Positions outside the slice
/// count at their image inside it. The caller ensures `L > 2 (2 r_max + skin)`, so that a pair
/// meets at most one image within reach.
pub fn build_pairs_periodic(
    pos: &[DVec3],
    radius: &[f64],
    skin: f64,
    period_y: Option<f64>,
    out: &mut Vec<Pair>,
) -> Result<()> {
    out.clear();
    let n = pos.len();
    if n < 2 {
        return Ok(());
    }
    let wrap = |p: DVec3| match period_y {
        Some(l) => DVec3::new(p.x, p.y.rem_euclid(l), p.z),
        None => p,
    };
    let (mut lo, mut hi) = (wrap(pos[0]), wrap(pos[0]));
    for p in pos {
        lo = lo.min(wrap(*p));
        hi = hi.max(wrap(*p));
    }
    if let Some(l) = period_y {
        (lo.y, hi.y) = (0.0, l);
    }
    let mut sorted_r: Vec<f64> = radius.to_vec();
    let mid = n / 2;
    let r_med = *sorted_r.select_nth_unstable_by(mid, f64::total_cmp).1;
    let extent = hi - lo;
    let mut cell = (2.0 * r_med + skin).max(1e-12);
    // At most ~8 cells per particle (a sparse cloud of fines must not allocate a huge grid).
    let cells_for = |c: f64| ((extent / c).floor() + DVec3::ONE).element_product();
    while cells_for(cell) > 8.0 * n as f64 + 27.0 {
        cell *= 1.5;
    }
    let dims = (extent / cell).floor().as_ivec3() + glam::IVec3::ONE;
    let (nx, mut ny, nz) = (dims.x.max(1) as usize, dims.y.max(1) as usize, dims.z.max(1) as usize);
    // Periodic: a whole number of cells, none smaller than `cell`, spans the period.
    let mut cell_y = cell;
    if let Some(l) = period_y {
        ny = ((l / cell).floor() as usize).max(1);
        cell_y = l / ny as f64;
    }
    let cell_of = |p: DVec3| -> (usize, usize, usize) {
        let p = wrap(p) - lo;
        let c = DVec3::new(p.x / cell, p.y / cell_y, p.z / cell).floor();
        ((c.x as usize).min(nx - 1), (c.y as usize).min(ny - 1), (c.z as usize).min(nz - 1))
    };
    // Counting sort of particles into cells.
    let ncell = nx * ny * nz;
    let mut start = vec![0u32; ncell + 1];
    let idx = |c: (usize, usize, usize)| (c.2 * ny + c.1) * nx + c.0;
    let cells: Vec<usize> = pos.iter().map(|&p| idx(cell_of(p))).collect();
    for &c in &cells {
        start[c + 1] += 1;
    }
    for k in 0..ncell {
        start[k + 1] += start[k];
    }
    let mut fill = start.clone();
    let mut sorted = vec![0u32; n];
    for (i, &c) in cells.iter().enumerate() {
        sorted[fill[c] as usize] = i as u32;
        fill[c] += 1;
    }
    let mut rows: Vec<usize> = Vec::new();
    for i in 0..n {
        let ri = radius[i];
        let (cx, cy, cz) = cell_of(pos[i]);
        let reach_max = 2.0 * ri + skin;
        let reach_cells = |c: f64| {
            let q = reach_max / c;
            if q <= 1.0 + 1e-12 { 1 } else { q.ceil() as i64 }
        };
        let k = reach_cells(cell);
        // Saturating: a reach of more cells than the grid has (a huge particle) covers the grid.
        let range = |c: usize, m: usize| {
            ((c as i64).saturating_sub(k).max(0) as usize, ((c as i64).saturating_add(k) as usize).min(m - 1))
        };
        let (z0, z1) = range(cz, nz);
        let (x0, x1) = range(cx, nx);
        rows.clear();
        match period_y {
            None => {
                let (y0, y1) = range(cy, ny);
                rows.extend(y0..=y1);
            }
            Some(_) => {
                let ky = reach_cells(cell_y);
                if 2 * ky + 1 >= ny as i64 {
                    rows.extend(0..ny);
                } else {
                    rows.extend((-ky..=ky).map(|d| (cy as i64 + d).rem_euclid(ny as i64) as usize));
                }
            }
        }
        for z in z0..=z1 {
            for &y in &rows {
                let row = idx((0, y, z));
                let (a, b) = (start[row + x0] as usize, start[row + x1 + 1] as usize);
                for &j in &sorted[a..b] {
                    let ju = j as usize;
                    let rj = radius[ju];
                    // The larger member finds the pair (ties: the lower index).
                    if rj > ri || (rj == ri && ju <= i) {
                        continue;
                    }
                    let reach = ri + rj + skin;
                    let d = nearest_image(pos[i] - pos[ju], period_y);
                    if d.length_squared() < reach * reach {
                        if out.len() >= MAX_PAIRS {
                            return Err(too_many_pairs(n, radius, skin));
                        }
                        out.push(if i < ju { (i as u32, j) } else { (j, i as u32) });
                    }
                }
            }
        }
    }
    out.sort_unstable();
    Ok(())
}

/// The error of a neighbour list beyond [`MAX_PAIRS`].
fn too_many_pairs(n: usize, radius: &[f64], skin: f64) -> DemError {
    let (lo, hi) = radius.iter().fold((f64::INFINITY, 0.0_f64), |(a, b), &r| (a.min(r), b.max(r)));
    DemError::Invalid(comminute_core::CoreError::InsufficientData(format!(
        "the neighbour list of {n} particles would hold more than {MAX_PAIRS} pairs (about {:.1} GB with their \
         contact state; radii {:.3e} .. {:.3e} m, skin {:.3e} m): the particles are packed far more densely than \
         spheres can be, or fines sit among particles so much larger that each fine has thousands of neighbours; \
         coarsen the finest size (e.g. a lower cutoff_ratio of the progeny) or fewer particles",
        MAX_PAIRS as f64 * 200e-9,
        lo,
        hi,
        skin
    )))
}

/// The shift to add to a separation `dy` along a periodic axis of period `l` to get the
/// separation of the nearest images (`|dy + shift| <= l / 2`).
#[inline]
pub fn periodic_shift(dy: f64, l: f64) -> f64 {
    -l * (dy / l).round()
}

/// The separation `d` of two points made that of their nearest images along a periodic y axis
/// of period `period_y` (`d` itself without one).
#[inline]
pub fn nearest_image(mut d: DVec3, period_y: Option<f64>) -> DVec3 {
    if let Some(l) = period_y {
        d.y += periodic_shift(d.y, l);
    }
    d
}

/// `v` in the order `order` (its item `order[k]` at `k`), when it holds an item per particle
/// (derived arrays that are empty or stale are left to be rebuilt).
pub(crate) fn reorder<T: Clone>(v: &mut Vec<T>, order: &[usize]) {
    if v.len() == order.len() {
        *v = order.iter().map(|&o| v[o].clone()).collect();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Uniform numbers in [0, 1) from a fixed-seed linear congruential generator.
    fn uniform(seed: u64) -> impl FnMut() -> f64 {
        let mut s = seed;
        move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn matches_brute_force() {
        // A deterministic pseudo-random cloud.
        let n = 300;
        let mut pos = Vec::new();
        let mut rnd = uniform(12345u64);
        for _ in 0..n {
            pos.push(DVec3::new(rnd(), rnd() * 0.5, rnd() * 0.3));
        }
        let radius: Vec<f64> = (0..n).map(|k| 0.01 + 0.01 * (k % 3) as f64).collect();
        let mut pairs = Vec::new();
        build_pairs(&pos, &radius, 0.005, &mut pairs).unwrap();
        let mut brute = Vec::new();
        for i in 0..n {
            for j in i + 1..n {
                let reach = radius[i] + radius[j] + 0.005;
                if pos[i].distance_squared(pos[j]) < reach * reach {
                    brute.push((i as u32, j as u32));
                }
            }
        }
        assert_eq!(pairs, brute);
        assert!(!pairs.is_empty());
    }

    #[test]
    fn matches_brute_force_with_a_size_ratio_of_twenty() {
        // A few 25 mm balls among many 1.25 mm fines, and a sparse far-away particle.
        let mut rnd = uniform(777u64);
        let (mut pos, mut radius) = (Vec::new(), Vec::new());
        for k in 0..1500 {
            pos.push(DVec3::new(rnd(), rnd(), rnd()) * 0.1);
            radius.push(if k % 100 == 0 { 0.0125 } else { 0.000625 * (1.0 + rnd()) });
        }
        pos.push(DVec3::splat(0.5));
        radius.push(0.001);
        let skin = 0.0025;
        let mut pairs = Vec::new();
        build_pairs(&pos, &radius, skin, &mut pairs).unwrap();
        let mut brute = Vec::new();
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                let reach = radius[i] + radius[j] + skin;
                if pos[i].distance_squared(pos[j]) < reach * reach {
                    brute.push((i as u32, j as u32));
                }
            }
        }
        assert_eq!(pairs, brute);
        assert!(pairs.iter().any(|&(i, _)| i % 100 == 0));
    }

    #[test]
    fn periodic_matches_brute_force_with_nearest_images() {
        let mut rnd = uniform(4242u64);
        // A slice 0.11 m long; some positions a little outside it (between rebuilds).
        let l = 0.11;
        let (mut pos, mut radius) = (Vec::new(), Vec::new());
        for k in 0..400 {
            pos.push(DVec3::new(rnd() * 0.3, rnd() * (l + 0.004) - 0.002, rnd() * 0.2));
            radius.push(0.008 + 0.004 * (k % 3) as f64);
        }
        let skin = 0.0025;
        let mut pairs = Vec::new();
        build_pairs_periodic(&pos, &radius, skin, Some(l), &mut pairs).unwrap();
        let mut brute = Vec::new();
        let mut across = 0;
        for i in 0..pos.len() {
            for j in i + 1..pos.len() {
                let reach = radius[i] + radius[j] + skin;
                let d = pos[i] - pos[j];
                let images = [-1.0, 0.0, 1.0].map(|m| DVec3::new(d.x, d.y + m * l, d.z).length());
                let nearest = images.iter().cloned().fold(f64::INFINITY, f64::min);
                if nearest < reach {
                    brute.push((i as u32, j as u32));
                    across += usize::from(images[1] >= reach);
                }
            }
        }
        assert_eq!(pairs, brute);
        assert!(across > 20, "pairs through the boundary: {across}");
        // Without the period those pairs are missed.
        let mut plain = Vec::new();
        build_pairs(&pos, &radius, skin, &mut plain).unwrap();
        assert_eq!(plain.len() + across, brute.len());
        assert_eq!(periodic_shift(0.1, l), -l);
        assert_eq!(periodic_shift(-0.06, l), l);
        assert_eq!(periodic_shift(0.05, l), 0.0);
    }
}
