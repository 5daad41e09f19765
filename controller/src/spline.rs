//! Cubic interpolating splines with the not-a-knot end condition (scipy's and toppra's default),
//! used for the joint path q̂_d(s) and for pose-list paths.

use nalgebra::SVector;

/// A C² cubic spline through (s_k, y_k), k = 0..n−1, vector-valued, not-a-knot ends. With 3 knots it is
/// the parabola through them, with 2 the straight line. Evaluation is allocation-free.
#[derive(Clone, Debug, PartialEq)]
pub struct CubicSpline<const D: usize> {
    knots: Vec<f64>,
    values: Vec<SVector<f64, D>>,
    /// Second derivatives at the knots.
    m: Vec<SVector<f64, D>>,
}

/// A value of a spline and its first two derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SplinePoint<const D: usize> {
    pub y: SVector<f64, D>,
    pub dy: SVector<f64, D>,
    pub ddy: SVector<f64, D>,
}

/// Knots and values that do not make a spline.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SplineError {
    #[error("a spline needs at least 2 knots and one value per knot (got {knots} knots, {values} values)")]
    TooFew { knots: usize, values: usize },
    #[error("knots must be finite and strictly increasing: knot {k} is {value} after {previous}")]
    Knots { k: usize, value: f64, previous: f64 },
    #[error("value at knot {k} (s = {s}) is not finite")]
    NotFinite { k: usize, s: f64 },
}

impl<const D: usize> CubicSpline<D> {
    /// Interpolates; knots must be strictly increasing and finite, at least 2.
    pub fn new(knots: &[f64], values: &[SVector<f64, D>]) -> Result<Self, SplineError> {
        let n = knots.len();
        if n < 2 || values.len() != n {
            return Err(SplineError::TooFew {
                knots: n,
                values: values.len(),
            });
        }
        for k in 1..n {
            if !(knots[k] > knots[k - 1]) || !knots[k].is_finite() {
                return Err(SplineError::Knots {
                    k,
                    value: knots[k],
                    previous: knots[k - 1],
                });
            }
        }
        if let Some(k) = values.iter().position(|v| v.iter().any(|x| !x.is_finite())) {
            return Err(SplineError::NotFinite { k, s: knots[k] });
        }
        let m = second_derivatives(knots, values);
        Ok(CubicSpline {
            knots: knots.to_vec(),
            values: values.to_vec(),
            m,
        })
    }

    pub fn knots(&self) -> &[f64] {
        &self.knots
    }

    pub fn values(&self) -> &[SVector<f64, D>] {
        &self.values
    }

    /// Index k of the segment [s_k, s_{k+1}] holding s (clamped to the end segments).
    pub fn segment(&self, s: f64) -> usize {
        let n = self.knots.len();
        if !(s > self.knots[0]) {
            return 0;
        }
        // partition_point: first knot > s.
        let k = self.knots.partition_point(|&x| x <= s);
        k.saturating_sub(1).min(n - 2)
    }

    /// Value and derivatives at s; outside the knots the end cubics are extended.
    pub fn eval(&self, s: f64) -> SplinePoint<D> {
        self.eval_in(self.segment(s), s)
    }

    /// As [`eval`](Self::eval), in a known segment.
    pub fn eval_in(&self, k: usize, s: f64) -> SplinePoint<D> {
        let h = self.knots[k + 1] - self.knots[k];
        let a = (self.knots[k + 1] - s) / h;
        let b = (s - self.knots[k]) / h;
        let (y0, y1, m0, m1) = (
            &self.values[k],
            &self.values[k + 1],
            &self.m[k],
            &self.m[k + 1],
        );
        let y = y0 * a + y1 * b + (m0 * (a * a * a - a) + m1 * (b * b * b - b)) * (h * h / 6.0);
        let dy = (y1 - y0) / h + (m1 * (3.0 * b * b - 1.0) - m0 * (3.0 * a * a - 1.0)) * (h / 6.0);
        let ddy = m0 * a + m1 * b;
        SplinePoint { y, dy, ddy }
    }
}

/// Solves for the knot second derivatives with not-a-knot ends (third derivative continuous at the second
/// and the second-to-last knot), reduced to a tridiagonal system on the interior knots.
fn second_derivatives<const D: usize>(x: &[f64], y: &[SVector<f64, D>]) -> Vec<SVector<f64, D>> {
    let n = x.len();
    let zero = SVector::<f64, D>::zeros();
    if n == 2 {
        return vec![zero; 2];
    }
    let h: Vec<f64> = (0..n - 1).map(|k| x[k + 1] - x[k]).collect();
    let slope: Vec<SVector<f64, D>> = (0..n - 1).map(|k| (y[k + 1] - y[k]) / h[k]).collect();
    if n == 3 {
        // The parabola through three points: constant second derivative.
        let c = (slope[1] - slope[0]) * (2.0 / (h[0] + h[1]));
        return vec![c; 3];
    }
    // Interior equations k = 1..n-2: h_{k-1} M_{k-1} + 2(h_{k-1}+h_k) M_k + h_k M_{k+1} = 6 (slope_k − slope_{k-1}).
    // Not-a-knot: M_0 = M_1 + h_0 (M_1 − M_2)/h_1 and M_{n-1} = M_{n-2} + h_{n-2}(M_{n-2} − M_{n-3})/h_{n-3}.
    let m = n - 2; // unknowns M_1..M_{n-2}
    let mut lower = vec![0.0; m];
    let mut diag = vec![0.0; m];
    let mut upper = vec![0.0; m];
    let mut rhs = vec![zero; m];
    for i in 0..m {
        let k = i + 1;
        lower[i] = h[k - 1];
        diag[i] = 2.0 * (h[k - 1] + h[k]);
        upper[i] = h[k];
        rhs[i] = (slope[k] - slope[k - 1]) * 6.0;
    }
    // Substitute M_0 into the first row.
    let (h0, h1) = (h[0], h[1]);
    diag[0] += lower[0] * (1.0 + h0 / h1);
    upper[0] -= lower[0] * h0 / h1;
    lower[0] = 0.0;
    // Substitute M_{n-1} into the last row.
    let (ha, hb) = (h[n - 2], h[n - 3]);
    let u = upper[m - 1];
    diag[m - 1] += u * (1.0 + ha / hb);
    lower[m - 1] -= u * ha / hb;
    upper[m - 1] = 0.0;
    // Thomas algorithm (with m == 2 the two substitutions make a 2×2 system, which it also solves).
    for i in 1..m {
        let w = lower[i] / diag[i - 1];
        diag[i] -= w * upper[i - 1];
        let r = rhs[i - 1] * w;
        rhs[i] -= r;
    }
    let mut sol = vec![zero; m];
    sol[m - 1] = rhs[m - 1] / diag[m - 1];
    for i in (0..m - 1).rev() {
        sol[i] = (rhs[i] - sol[i + 1] * upper[i]) / diag[i];
    }
    let mut out = Vec::with_capacity(n);
    out.push(sol[0] + (sol[0] - sol[1]) * (h0 / h1));
    out.extend_from_slice(&sol);
    out.push(sol[m - 1] + (sol[m - 1] - sol[m - 2]) * (ha / hb));
    out
}
