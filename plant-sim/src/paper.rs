//! The published numbers of the paper's simulation study, for side-by-side comparison.
//!
//! Source: Z. Jia, Y. Karayiannidis, B. Olofsson, "A Study of Task-Space Path-Velocity Control for
//! Torque-Limited Redundant Manipulators under Uncertainties", Lund University, 2025, Table I (5 % link-length
//! error) and Table II (5 % length and 10 % mass error); nominal time T_nom = 0.586 s (§VI).

use serde::Serialize;

/// The paper's T_nom of the circle on the +5 % length model (s).
pub const PAPER_T_NOM: f64 = 0.586;

/// One row of Table I or II.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PaperRow {
    pub rmse_pos_mm: f64,
    pub rmse_angle_rad: f64,
    pub emax_pos_mm: f64,
    pub emax_angle_rad: f64,
    pub t: f64,
    /// ΔP as a fraction, as printed (Table II prints 0 for Controller 3 with T = 0.559).
    pub dp: f64,
    pub k_gamma: Option<f64>,
    pub k_q: Option<f64>,
    pub d_q: f64,
}

const fn row(v: [f64; 6], k_gamma: Option<f64>, k_q: Option<f64>, d_q: f64) -> PaperRow {
    PaperRow {
        rmse_pos_mm: v[0],
        rmse_angle_rad: v[1],
        emax_pos_mm: v[2],
        emax_angle_rad: v[3],
        t: v[4],
        dp: v[5],
        k_gamma,
        k_q,
        d_q,
    }
}

/// Table I: rows C1, C2, C3 without PVC, then with PVC.
const TABLE_I: [PaperRow; 6] = [
    row(
        [11.792, 0.078, 37.852, 0.210, 0.586, 0.0],
        None,
        Some(100.0),
        20.0,
    ),
    row([1.136, 0.024, 3.349, 0.074, 0.586, 0.0], None, None, 100.0),
    row(
        [30.468, 0.393, 69.540, 0.882, 0.586, 0.0],
        None,
        Some(100.0),
        20.0,
    ),
    row(
        [24.686, 0.260, 70.016, 0.579, 0.767, 0.309],
        Some(3000.0),
        Some(100.0),
        20.0,
    ),
    row(
        [0.562, 0.003, 0.871, 0.006, 0.642, 0.096],
        Some(750.0),
        None,
        100.0,
    ),
    row(
        [0.598, 0.004, 0.995, 0.007, 0.625, 0.067],
        Some(12.0),
        Some(100.0),
        20.0,
    ),
];

/// Table II, same order.
const TABLE_II: [PaperRow; 6] = [
    row(
        [8.732, 0.100, 23.757, 0.236, 0.586, 0.0],
        None,
        Some(100.0),
        20.0,
    ),
    row([2.504, 0.067, 7.696, 0.193, 0.586, 0.0], None, None, 100.0),
    row(
        [22.373, 0.317, 54.840, 0.748, 0.559, 0.0],
        None,
        Some(100.0),
        20.0,
    ),
    row(
        [26.252, 0.283, 72.520, 0.620, 0.779, 0.329],
        Some(3000.0),
        Some(100.0),
        20.0,
    ),
    row(
        [0.648, 0.004, 0.996, 0.006, 0.674, 0.150],
        Some(2200.0),
        None,
        100.0,
    ),
    row(
        [0.677, 0.004, 1.073, 0.007, 0.669, 0.142],
        Some(12.0),
        Some(100.0),
        20.0,
    ),
];

/// The paper's row for scenario 0 (Table I) or 1 (Table II), controller 1..3, with or without PVC.
pub fn paper_row(scenario: usize, controller: u8, pvc: bool) -> Option<PaperRow> {
    let table = match scenario {
        0 => &TABLE_I,
        1 => &TABLE_II,
        _ => return None,
    };
    let c = (controller as usize).checked_sub(1).filter(|&c| c < 3)?;
    Some(table[c + if pvc { 3 } else { 0 }])
}
