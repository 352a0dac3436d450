//! Broad phase: a Verlet pair list with a skin, built from a uniform cell grid (cost linear in
//! the number of particles), rebuilt when any particle has moved more than half the skin.
//!
//! Pairs are kept sorted by `(i, j)`, `i < j`, so that contact histories can be carried across
//! rebuilds by a linear merge and every loop over pairs runs in the same order on every run.

use glam::DVec3;

/// A candidate pair `(i, j)`, `i < j`.
pub type Pair = (u32, u32);

/// Builds the sorted list of pairs whose surfaces are closer than `skin` (m).
///
/// Cell lists whose cell size follows the **typical** particle, not the largest: the cell edge
/// is `2 r_med + skin` (`r_med` the median radius, enlarged if the grid would have more than
/// eight cells per particle). Each pair is found by its larger member (ties by index), which
/// searches the cells within `2 r_i + skin` of its own; so with balls among fine progeny (size
/// ratios of 10 and more) the fines search their neighbouring cells only and the cost stays
/// linear in the particle count, and with one size it is the classic 27-cell search.
pub fn build_pairs(pos: &[DVec3], radius: &[f64], skin: f64, out: &mut Vec<Pair>) {
    out.clear();
    let n = pos.len();
    if n < 2 {
        return;
    }
    let (mut lo, mut hi) = (pos[0], pos[0]);
    for p in pos {
        lo = lo.min(*p);
        hi = hi.max(*p);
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
    let (nx, ny, nz) = (dims.x.max(1) as usize, dims.y.max(1) as usize, dims.z.max(1) as usize);
    let cell_of = |p: DVec3| -> (usize, usize, usize) {
        let c = ((p - lo) / cell).floor();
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
    for i in 0..n {
        let ri = radius[i];
        let (cx, cy, cz) = cell_of(pos[i]);
        let reach_max = 2.0 * ri + skin;
        let q = reach_max / cell;
        let k = if q <= 1.0 + 1e-12 { 1 } else { q.ceil() as i64 };
        let range = |c: usize, m: usize| ((c as i64 - k).max(0) as usize, ((c as i64 + k) as usize).min(m - 1));
        let (z0, z1) = range(cz, nz);
        let (y0, y1) = range(cy, ny);
        let (x0, x1) = range(cx, nx);
        for z in z0..=z1 {
            for y in y0..=y1 {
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
                    if pos[i].distance_squared(pos[ju]) < reach * reach {
                        out.push(if i < ju { (i as u32, j) } else { (j, i as u32) });
                    }
                }
            }
        }
    }
    out.sort_unstable();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_brute_force() {
        // A deterministic pseudo-random cloud.
        let n = 300;
        let mut pos = Vec::new();
        let mut s = 12345u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..n {
            pos.push(DVec3::new(rnd(), rnd() * 0.5, rnd() * 0.3));
        }
        let radius: Vec<f64> = (0..n).map(|k| 0.01 + 0.01 * (k % 3) as f64).collect();
        let mut pairs = Vec::new();
        build_pairs(&pos, &radius, 0.005, &mut pairs);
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
        let mut s = 777u64;
        let mut rnd = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut pos, mut radius) = (Vec::new(), Vec::new());
        for k in 0..1500 {
            pos.push(DVec3::new(rnd(), rnd(), rnd()) * 0.1);
            radius.push(if k % 100 == 0 { 0.0125 } else { 0.000625 * (1.0 + rnd()) });
        }
        pos.push(DVec3::splat(0.5));
        radius.push(0.001);
        let skin = 0.0025;
        let mut pairs = Vec::new();
        build_pairs(&pos, &radius, skin, &mut pairs);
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
}
