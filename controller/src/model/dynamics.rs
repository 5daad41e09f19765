//! Joint-space dynamics `B(q) q̈ + n(q, q̇) = τ` (eq. (3) of the paper): recursive Newton–Euler (RNEA),
//! the composite-rigid-body algorithm (CRBA), gravity, and forward dynamics.
//!
//! Quantities are expressed in the base frame. Gravity enters RNEA as the base acceleration `−g`.

use super::kinematics::forward_kinematics;
use super::{Data, Matrix7, Model, Vector7, NJ};
use nalgebra::{Matrix3, Vector3};

/// Inverse dynamics τ = B(q) q̈ + n(q, q̇) by the recursive Newton–Euler algorithm.
pub fn rnea(model: &Model, data: &mut Data, q: &Vector7, qd: &Vector7, qdd: &Vector7) -> Vector7 {
    forward_kinematics(model, data, q);
    rnea_from_frames(model, data, qd, qdd)
}

/// RNEA from the frames of the last forward kinematics.
pub(crate) fn rnea_from_frames(model: &Model, data: &Data, qd: &Vector7, qdd: &Vector7) -> Vector7 {
    let mut force = [Vector3::zeros(); NJ];
    let mut moment = [Vector3::zeros(); NJ];
    // Outward pass: angular velocity w, angular acceleration wd, acceleration a of the frame origin.
    let mut w = Vector3::zeros();
    let mut wd = Vector3::zeros();
    let mut a = -model.gravity;
    let mut p_prev = Vector3::zeros();
    for i in 0..NJ {
        let f = &data.o_m[i];
        let r = f.p - p_prev;
        a += wd.cross(&r) + w.cross(&w.cross(&r));
        let z = f.r.column(2);
        let zq = z * qd[i];
        wd += w.cross(&zq) + z * qdd[i];
        w += zq;
        p_prev = f.p;
        let link = &model.links[i];
        let rc = f.r * link.com;
        let ac = a + wd.cross(&rc) + w.cross(&w.cross(&rc));
        // Euler's equation in link coordinates, rotated back to the base frame.
        let wl = f.r.tr_mul(&w);
        let wdl = f.r.tr_mul(&wd);
        let n_local = link.inertia * wdl + wl.cross(&(link.inertia * wl));
        force[i] = ac * link.mass;
        // Moment about the frame origin of the link's own inertial wrench.
        moment[i] = f.r * n_local + rc.cross(&force[i]);
    }
    // Inward pass: wrench transmitted by joint i, moments about the joint-i origin.
    let mut tau = Vector7::zeros();
    let mut f_child = Vector3::zeros();
    let mut n_child = Vector3::zeros();
    let mut p_child = data.o_m[NJ - 1].p;
    for i in (0..NJ).rev() {
        let p = data.o_m[i].p;
        n_child = moment[i] + n_child + (p_child - p).cross(&f_child);
        f_child += force[i];
        p_child = p;
        tau[i] = data.o_m[i].r.column(2).dot(&n_child);
    }
    tau
}

/// Coriolis, centrifugal and gravity torques n(q, q̇) = RNEA(q, q̇, 0).
pub fn nonlinear_effects(model: &Model, data: &mut Data, q: &Vector7, qd: &Vector7) -> Vector7 {
    rnea(model, data, q, qd, &Vector7::zeros())
}

/// Gravity torques g(q) = RNEA(q, 0, 0).
pub fn gravity(model: &Model, data: &mut Data, q: &Vector7) -> Vector7 {
    forward_kinematics(model, data, q);
    let mut tau = Vector7::zeros();
    let mut mass = 0.0;
    let mut h = Vector3::zeros(); // first moment Σ m c of the links beyond joint i
    for i in (0..NJ).rev() {
        let f = &data.o_m[i];
        let link = &model.links[i];
        mass += link.mass;
        h += (f.p + f.r * link.com) * link.mass;
        tau[i] =
            f.r.column(2)
                .dot(&(h - f.p * mass).cross(&(-model.gravity)));
    }
    tau
}

/// The joint-space inertia matrix B(q) by the composite-rigid-body algorithm (symmetric).
pub fn crba(model: &Model, data: &mut Data, q: &Vector7) -> Matrix7 {
    forward_kinematics(model, data, q);
    crba_from_frames(model, data)
}

/// CRBA from the frames of the last forward kinematics. The composite body of links i..7 is described by
/// its mass, first moment h = Σ m c and rotational inertia about the base origin; its momentum for a unit
/// rate of joint i, paired with the motion of joint j ≤ i, gives B_ji.
pub(crate) fn crba_from_frames(model: &Model, data: &Data) -> Matrix7 {
    // Pass 1, independent per link (no dependency chain, so the CPU overlaps the links): the joint axis z,
    // the moment arm p × z, the first moment m c and the rotational inertia about the base origin
    // R I_c Rᵀ + m(|c|² E − c cᵀ), stored as its upper triangle [xx, xy, xz, yy, yz, zz].
    let mut z = [Vector3::zeros(); NJ];
    let mut pz = [Vector3::zeros(); NJ];
    let mut mc = [Vector3::zeros(); NJ];
    let mut jl = [[0.0f64; 6]; NJ];
    for k in 0..NJ {
        let f = &data.o_m[k];
        let link = &model.links[k];
        let r = &f.r;
        z[k] = r.column(2).into_owned();
        pz[k] = f.p.cross(&z[k]);
        let c = f.p + r * link.com;
        let m = link.mass;
        mc[k] = c * m;
        // R I_c Rᵀ = (R L)(R L)ᵀ with the precomputed lower Cholesky factor L of I_c.
        let l = &model.inertia_sqrt[k];
        let (r0, r1, r2) = (r.column(0), r.column(1), r.column(2));
        let a = Matrix3::from_columns(&[
            r0 * l[(0, 0)] + r1 * l[(1, 0)] + r2 * l[(2, 0)],
            r1 * l[(1, 1)] + r2 * l[(2, 1)],
            r2 * l[(2, 2)],
        ]);
        let dot = |p: usize, q: usize| {
            a[(p, 0)] * a[(q, 0)] + a[(p, 1)] * a[(q, 1)] + a[(p, 2)] * a[(q, 2)]
        };
        let c2 = c.norm_squared();
        jl[k] = [
            dot(0, 0) + m * (c2 - c.x * c.x),
            dot(0, 1) - m * c.x * c.y,
            dot(0, 2) - m * c.x * c.z,
            dot(1, 1) + m * (c2 - c.y * c.y),
            dot(1, 2) - m * c.y * c.z,
            dot(2, 2) + m * (c2 - c.z * c.z),
        ];
    }
    // Pass 2, from the tip: composite sums and the momentum of the composite body i..7 for a unit rate of
    // joint i, paired with every joint j ≤ i.
    let mut b = Matrix7::zeros();
    let mut mass = 0.0;
    let mut h = Vector3::zeros();
    let mut jo = [0.0f64; 6];
    for i in (0..NJ).rev() {
        for (acc, v) in jo.iter_mut().zip(&jl[i]) {
            *acc += v;
        }
        mass += model.links[i].mass;
        h += mc[i];
        let p = &data.o_m[i].p;
        let zi = &z[i];
        let jz = Vector3::new(
            jo[0] * zi.x + jo[1] * zi.y + jo[2] * zi.z,
            jo[1] * zi.x + jo[3] * zi.y + jo[4] * zi.z,
            jo[2] * zi.x + jo[4] * zi.y + jo[5] * zi.z,
        );
        let ang = jz - h.cross(&zi.cross(p));
        let lin = zi.cross(&(h - p * mass));
        // Column i of the upper triangle; mirrored below.
        for j in 0..=i {
            b[(j, i)] = z[j].dot(&ang) + pz[j].dot(&lin);
        }
    }
    for i in 0..NJ {
        for j in 0..i {
            b[(i, j)] = b[(j, i)];
        }
    }
    b
}

/// Forward dynamics q̈ = B(q)⁻¹ (τ − n(q, q̇)) by a Cholesky solve of the CRBA matrix.
/// `None` when B is not positive definite (a non-finite state).
pub fn forward_dynamics(
    model: &Model,
    data: &mut Data,
    q: &Vector7,
    qd: &Vector7,
    tau: &Vector7,
) -> Option<Vector7> {
    let n = nonlinear_effects(model, data, q, qd);
    let b = crba_from_frames(model, data);
    let chol = b.cholesky()?;
    let qdd = chol.solve(&(tau - n));
    qdd.iter().all(|v| v.is_finite()).then_some(qdd)
}

/// The model terms of one control tick from a single forward pass: TCP kinematics (pose, Jacobian,
/// twist, J̇q̇), B(q) and n(q, q̇).
pub fn tick_terms(
    model: &Model,
    data: &mut Data,
    q: &Vector7,
    qd: &Vector7,
) -> (super::TcpKinematics, Matrix7, Vector7) {
    let k = super::tcp_kinematics(model, data, q, qd);
    let b = crba_from_frames(model, data);
    let n = rnea_from_frames(model, data, qd, &Vector7::zeros());
    (k, b, n)
}

/// Kinetic energy ½ q̇ᵀ B(q) q̇.
pub fn kinetic_energy(model: &Model, data: &mut Data, q: &Vector7, qd: &Vector7) -> f64 {
    0.5 * qd.dot(&(crba(model, data, q) * qd))
}

/// Potential energy −Σ m_i g·c_i (zero at the base origin).
pub fn potential_energy(model: &Model, data: &mut Data, q: &Vector7) -> f64 {
    forward_kinematics(model, data, q);
    (0..NJ)
        .map(|i| {
            let f = &data.o_m[i];
            let l = &model.links[i];
            -l.mass * model.gravity.dot(&(f.p + f.r * l.com))
        })
        .sum()
}

/// Joint friction torque of Gaz et al. (2019) at joint velocities q̇ (zero when the model has none).
pub fn friction_torque(model: &Model, qd: &Vector7) -> Vector7 {
    match &model.friction {
        None => Vector7::zeros(),
        Some(f) => Vector7::from_fn(|i, _| {
            let (p1, p2, p3) = (f[i].phi1, f[i].phi2, f[i].phi3);
            p1 / (1.0 + (-p2 * (qd[i] + p3)).exp()) - p1 / (1.0 + (-p2 * p3).exp())
        }),
    }
}

/// One classical Runge–Kutta step of q̈ = f(q, q̇) over `h`: the increments (Δq, Δq̇) to add to (q, q̇).
/// None when `f` does (a forward dynamics that failed). The plant simulator and the tests integrate with it.
pub fn rk4_increment(
    q: &Vector7,
    dq: &Vector7,
    h: f64,
    mut f: impl FnMut(&Vector7, &Vector7) -> Option<Vector7>,
) -> Option<(Vector7, Vector7)> {
    let (q, v) = (*q, *dq);
    let k1v = f(&q, &v)?;
    let k2q = v + k1v * (h / 2.0);
    let k2v = f(&(q + v * (h / 2.0)), &k2q)?;
    let k3q = v + k2v * (h / 2.0);
    let k3v = f(&(q + k2q * (h / 2.0)), &k3q)?;
    let k4q = v + k3v * h;
    let k4v = f(&(q + k3q * h), &k4q)?;
    Some((
        (v + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0),
        (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (h / 6.0),
    ))
}
