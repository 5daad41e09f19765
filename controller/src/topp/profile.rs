//! The nominal profile ṡ_r(s), s̈_r(s) and its lookup (docs/equations.md §6.9).
//!
//! The profile is stored as nodes (s_i, x_i = ṡ_i²) with u_i = s̈ constant on [s_i, s_{i+1}] and
//! x_{i+1} = x_i + 2Δ_i u_i. Then ṡ_r(s) = √max(0, x_i + 2u_i(s − s_i)) and s̈_r(s) = u_i, which satisfy
//! s̈_r = ṡ_r dṡ_r/ds exactly, so the nominal trajectory is a fixed point of the PVC law (22).

use serde::{Deserialize, Serialize};

/// A path-velocity profile: nodes `s` (N+1), `x = ṡ²` at the nodes, `u = s̈` per interval (N), recomputed as
/// `(x_{i+1} − x_i)/(2Δ_i)`, and the controllable sets K_i = `(x_lo, x_hi)` of the backward pass.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    pub s: Vec<f64>,
    pub x: Vec<f64>,
    pub u: Vec<f64>,
    pub controllable: Vec<(f64, f64)>,
}

/// The interval i of a strictly increasing grid with `grid[i] ≤ s < grid[i + 1]`, clamped to
/// `0..=grid.len() − 2` (0 for NaN or a grid of fewer than two points). O(1) on a uniform grid (the planner's:
/// the guess is verified), binary search otherwise. No allocation, no panic.
#[inline]
pub fn grid_segment(grid: &[f64], s: f64) -> usize {
    let n = grid.len().saturating_sub(1);
    if n == 0 {
        return 0;
    }
    let (s0, sn) = (grid[0], grid[n]);
    if s > s0 && s < sn {
        let g = ((((s - s0) / (sn - s0)) * n as f64) as usize).min(n - 1);
        if grid[g] <= s && s < grid[g + 1] {
            return g;
        }
    }
    grid.partition_point(|&v| v <= s)
        .saturating_sub(1)
        .min(n - 1)
}

impl Profile {
    /// The profile through the nodes (s_i, x_i), with u recomputed (docs/equations.md §6.9).
    pub fn from_nodes(s: Vec<f64>, x: Vec<f64>, controllable: Vec<(f64, f64)>) -> Profile {
        let u = s
            .windows(2)
            .zip(x.windows(2))
            .map(|(s, x)| (x[1] - x[0]) / (2.0 * (s[1] - s[0])))
            .collect();
        Profile {
            s,
            x,
            u,
            controllable,
        }
    }

    /// Number of intervals N.
    pub fn intervals(&self) -> usize {
        self.u.len()
    }

    /// ṡ at the nodes, √x_i.
    pub fn sdot(&self) -> Vec<f64> {
        self.x.iter().map(|&x| x.max(0.0).sqrt()).collect()
    }

    /// The nominal traversal time T_nom = Σ 2Δ_i/(√x_i + √x_{i+1}) (docs/equations.md §6.9); +∞ if the profile
    /// stops inside the path.
    pub fn t_nom(&self) -> f64 {
        self.times().last().copied().unwrap_or(0.0)
    }

    /// The time map t(s_i) at the nodes: t_0 = 0, t_{i+1} = t_i + 2Δ_i/(√x_i + √x_{i+1}) (exact for constant
    /// s̈ on each interval). Meant for plots.
    pub fn times(&self) -> Vec<f64> {
        let mut t = Vec::with_capacity(self.s.len());
        let mut acc = 0.0;
        if !self.s.is_empty() {
            t.push(0.0);
        }
        for (s, x) in self.s.windows(2).zip(self.x.windows(2)) {
            let v = x[0].max(0.0).sqrt() + x[1].max(0.0).sqrt();
            acc += 2.0 * (s[1] - s[0]) / v;
            t.push(acc);
        }
        t
    }

    /// The segment i with s_i ≤ s < s_{i+1} by binary search, clamped to 0..N−1 (`None` for NaN or a profile
    /// without intervals).
    pub fn segment(&self, s: f64) -> Option<usize> {
        let n = self.intervals();
        if s.is_nan() || n == 0 || self.s.len() != n + 1 {
            return None;
        }
        Some(grid_segment(&self.s, s))
    }

    /// (ṡ_r(s), s̈_r(s)) on segment i (docs/equations.md §6.9). s is clamped to [s_0, s_N]; at and beyond s_N, ṡ_r = √x_N
    /// exactly.
    fn eval_segment(&self, i: usize, s: f64) -> (f64, f64) {
        let n = self.intervals();
        let (Some(&si), Some(&xi), Some(&ui)) = (self.s.get(i), self.x.get(i), self.u.get(i))
        else {
            return (0.0, 0.0);
        };
        if let (Some(&s_end), Some(&x_end)) = (self.s.get(n), self.x.get(n)) {
            if i + 1 == n && s >= s_end {
                return (x_end.max(0.0).sqrt(), ui);
            }
        }
        let ds = (s - si).max(0.0);
        ((xi + 2.0 * ui * ds).max(0.0).sqrt(), ui)
    }

    /// (ṡ_r(s), s̈_r(s)) by binary search; s is clamped to [s_0, s_N]; NaN gives (0, 0).
    pub fn eval(&self, s: f64) -> (f64, f64) {
        match self.segment(s) {
            Some(i) => self.eval_segment(i, s),
            None => (0.0, 0.0),
        }
    }

    /// ṡ_r(s) = √max(0, x_i + 2u_i(s − s_i)) (docs/equations.md §6.9); clamped to [s_0, s_N], 0 for NaN.
    pub fn sdot_at(&self, s: f64) -> f64 {
        self.eval(s).0
    }

    /// s̈_r(s) = u_i (docs/equations.md §6.9); clamped to [s_0, s_N], 0 for NaN.
    pub fn sddot_at(&self, s: f64) -> f64 {
        self.eval(s).1
    }

    /// A lookup cursor that caches the segment index.
    pub fn cursor(&self) -> ProfileCursor<'_> {
        ProfileCursor {
            profile: self,
            seg: 0,
        }
    }
}

/// A profile lookup that caches the segment index, for a monotone s (one step per 1 ms tick). Any s order
/// works: a backward move or a jump of more than a few segments falls back to binary search. No allocation,
/// no panic.
#[derive(Clone, Copy, Debug)]
pub struct ProfileCursor<'a> {
    profile: &'a Profile,
    seg: usize,
}

/// Forward moves longer than this use binary search.
const WALK: usize = 8;

impl<'a> ProfileCursor<'a> {
    /// The cached segment index.
    pub fn index(&self) -> usize {
        self.seg
    }

    /// Moves to the segment of s (the same one [`Profile::segment`] returns) and returns it.
    pub fn seek(&mut self, s: f64) -> Option<usize> {
        let p = self.profile;
        let n = p.intervals();
        if s.is_nan() || n == 0 || p.s.len() != n + 1 {
            return None;
        }
        let start = p.s.get(self.seg).copied().unwrap_or(f64::INFINITY);
        if s < start {
            self.seg = p.segment(s)?;
            return Some(self.seg);
        }
        for _ in 0..WALK {
            match p.s.get(self.seg + 1) {
                Some(&next) if s >= next && self.seg + 1 < n => self.seg += 1,
                _ => return Some(self.seg),
            }
        }
        self.seg = p.segment(s)?;
        Some(self.seg)
    }

    /// (ṡ_r(s), s̈_r(s)), as [`Profile::eval`].
    pub fn eval(&mut self, s: f64) -> (f64, f64) {
        match self.seek(s) {
            Some(i) => self.profile.eval_segment(i, s),
            None => (0.0, 0.0),
        }
    }

    /// ṡ_r(s), as [`Profile::sdot_at`].
    pub fn sdot_at(&mut self, s: f64) -> f64 {
        self.eval(s).0
    }

    /// s̈_r(s), as [`Profile::sddot_at`].
    pub fn sddot_at(&mut self, s: f64) -> f64 {
        self.eval(s).1
    }
}
