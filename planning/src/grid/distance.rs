//! Exact Euclidean distance field of a grid (Felzenszwalb and Huttenlocher's linear-time
//! separable transform), measured between cell centres, with everything outside the map
//! counting as blocked.
//!
//! `at_cell(cx, cy)` is the distance in metres from the centre of `(cx, cy)` to the centre of
//! the nearest blocked cell (0 on a blocked cell). The collision checks in
//! [`crate::collision`] turn it into O(1) bounds on a point's clearance.
use super::OccupancyGrid;

/// Distances from each cell centre to the nearest blocked cell centre, metres.
#[derive(Debug, Clone)]
pub struct DistanceField {
    width: usize,
    height: usize,
    resolution: f64,
    dist_m: Vec<f32>,
}

const INF: f64 = 1e20;

/// One-dimensional squared distance transform of `f` into `d` (Felzenszwalb-Huttenlocher).
/// `v` and `z` are scratch buffers of length `n` and `n + 1`.
fn edt_1d(f: &[f64], d: &mut [f64], v: &mut [usize], z: &mut [f64]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = -INF;
    z[1] = INF;
    for q in 1..n {
        loop {
            let p = v[k];
            let s = ((f[q] + (q * q) as f64) - (f[p] + (p * p) as f64)) / (2.0 * q as f64 - 2.0 * p as f64);
            if s <= z[k] && k > 0 {
                k -= 1;
            } else if s <= z[k] {
                // k == 0 and the new parabola dominates from -inf: replace it.
                v[0] = q;
                z[0] = -INF;
                z[1] = INF;
                break;
            } else {
                k += 1;
                v[k] = q;
                z[k] = s;
                z[k + 1] = INF;
                break;
            }
        }
    }
    k = 0;
    for (q, dq) in d.iter_mut().enumerate().take(n) {
        while z[k + 1] < q as f64 {
            k += 1;
        }
        let p = v[k];
        let dx = q as f64 - p as f64;
        *dq = dx * dx + f[p];
    }
}

impl DistanceField {
    /// Computes the field in O(width * height). A one-cell blocked frame is added around the
    /// map so that the map's edge counts as a wall.
    pub fn new(grid: &OccupancyGrid, allow_unknown: bool) -> Self {
        let (w, h) = (grid.width(), grid.height());
        let (pw, ph) = (w + 2, h + 2);
        // Column pass, squared distances in cells, on the padded grid.
        let mut cols = vec![0f32; pw * ph];
        let n = pw.max(ph);
        let mut f = vec![0f64; n];
        let mut d = vec![0f64; n];
        let mut v = vec![0usize; n];
        let mut z = vec![0f64; n + 1];
        let blocked = |px: usize, py: usize| -> bool {
            px == 0 || py == 0 || px == pw - 1 || py == ph - 1 || grid.is_blocked(px - 1, py - 1, allow_unknown)
        };
        for px in 0..pw {
            for py in 0..ph {
                f[py] = if blocked(px, py) { 0.0 } else { INF };
            }
            edt_1d(&f[..ph], &mut d[..ph], &mut v[..ph], &mut z[..ph + 1]);
            for py in 0..ph {
                cols[py * pw + px] = d[py] as f32;
            }
        }
        // Row pass over the inner cells only, keeping the result in metres.
        let mut dist_m = vec![0f32; w * h];
        for py in 1..ph - 1 {
            for px in 0..pw {
                f[px] = cols[py * pw + px] as f64;
            }
            edt_1d(&f[..pw], &mut d[..pw], &mut v[..pw], &mut z[..pw + 1]);
            for cx in 0..w {
                dist_m[(py - 1) * w + cx] = (d[cx + 1].sqrt() * grid.resolution()) as f32;
            }
        }
        DistanceField { width: w, height: h, resolution: grid.resolution(), dist_m }
    }

    /// A field from values the caller vouches for, row by row (`dist_m[cy * width + cx]`):
    /// exactly 0 on the blocked cells and only there, and nowhere above the exact distance.
    /// The collision checks stay correct on such a field (they may then scan exactly where an
    /// exact field would have let them decide at once, or call a disc blocked that only just
    /// fits). `None` when the length does not match or a value is negative or not finite.
    pub fn from_values(width: usize, height: usize, resolution: f64, dist_m: Vec<f32>) -> Option<Self> {
        let ok = dist_m.len() == width * height && dist_m.iter().all(|d| d.is_finite() && *d >= 0.0);
        ok.then_some(DistanceField { width, height, resolution, dist_m })
    }

    /// Distance from the centre of `(cx, cy)` to the nearest blocked cell centre, metres.
    #[inline]
    pub fn at_cell(&self, cx: usize, cy: usize) -> f64 {
        self.dist_m[cy * self.width + cx] as f64
    }

    /// Cells along x.
    pub fn width(&self) -> usize {
        self.width
    }
    /// Cells along y.
    pub fn height(&self) -> usize {
        self.height
    }
    /// Cell edge, metres.
    pub fn resolution(&self) -> f64 {
        self.resolution
    }
    /// Bytes held by the field.
    pub fn heap_bytes(&self) -> usize {
        self.dist_m.len() * std::mem::size_of::<f32>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(grid: &OccupancyGrid, cx: usize, cy: usize) -> f64 {
        let (w, h) = (grid.width() as i64, grid.height() as i64);
        let mut best = f64::INFINITY;
        for y in -1..=h {
            for x in -1..=w {
                let outside = x < 0 || y < 0 || x >= w || y >= h;
                if outside || grid.is_blocked(x as usize, y as usize, false) {
                    let d = ((x - cx as i64) as f64).hypot((y - cy as i64) as f64);
                    best = best.min(d);
                }
            }
        }
        best * grid.resolution()
    }

    proptest! {
        #[test]
        fn matches_brute_force(w in 1usize..14, h in 1usize..14, seed in any::<u64>(), density in 0.0f64..0.4) {
            let mut state = seed | 1;
            let mut data = vec![0i8; w * h];
            for v in data.iter_mut() {
                state ^= state << 13; state ^= state >> 7; state ^= state << 17;
                if (state % 1000) as f64 / 1000.0 < density { *v = 100; }
            }
            let grid = OccupancyGrid::new(w, h, 0.25, (0.0, 0.0), data).unwrap();
            let field = DistanceField::new(&grid, false);
            for cy in 0..h { for cx in 0..w {
                let want = brute(&grid, cx, cy);
                prop_assert!((field.at_cell(cx, cy) - want).abs() < 1e-4, "({cx},{cy}) {} vs {want}", field.at_cell(cx, cy));
            }}
        }
    }

    #[test]
    fn the_map_edge_is_a_wall() {
        let grid = OccupancyGrid::free(5, 5, 1.0, (0.0, 0.0)).unwrap();
        let field = DistanceField::new(&grid, false);
        assert_eq!(field.at_cell(0, 0), 1.0);
        assert_eq!(field.at_cell(2, 2), 3.0);
    }
}
