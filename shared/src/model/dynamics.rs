//! Inverse dynamics (recursive Newton-Euler) and the mass matrix (composite
//! rigid body algorithm).

use nalgebra::{Matrix3, Vector3};

use super::kinematics::Kinematics;
use super::params::RigidBodyInertia;
use super::{JointVector, MassMatrix, skew};

/// tau = M(q) ddq + C(q, dq) dq + g(q) for gravity `gravity_m_s2` along -z.
pub(crate) fn rnea(
    links: &[RigidBodyInertia; 7],
    q: &[f64; 7],
    dq: &[f64; 7],
    ddq: &[f64; 7],
    gravity_m_s2: f64,
) -> JointVector {
    // Only the local transforms are needed; the end-effector offset is unused.
    let k = Kinematics::new(q, &nalgebra::Isometry3::identity());
    rnea_with(links, &k, dq, ddq, gravity_m_s2)
}

/// RNEA on precomputed kinematics, in link frames.
pub(crate) fn rnea_with(
    links: &[RigidBodyInertia; 7],
    k: &Kinematics,
    dq: &[f64; 7],
    ddq: &[f64; 7],
    gravity_m_s2: f64,
) -> JointVector {
    let z = Vector3::z();
    // Gravity enters as an upward acceleration of the base.
    let mut w = Vector3::zeros();
    let mut wd = Vector3::zeros();
    let mut a = Vector3::new(0.0, 0.0, gravity_m_s2);
    let mut force = [Vector3::zeros(); 7];
    let mut moment = [Vector3::zeros(); 7];
    for i in 0..7 {
        let rt = k.local_r[i].transpose();
        let p = k.local_p[i];
        // Acceleration of frame i's origin, in frame i.
        a = rt * (a + wd.cross(&p) + w.cross(&w.cross(&p)));
        let w_parent = rt * w;
        w = w_parent + z * dq[i];
        wd = rt * wd + w_parent.cross(&(z * dq[i])) + z * ddq[i];
        let body = &links[i];
        let c = body.com_m;
        let a_com = a + wd.cross(&c) + w.cross(&w.cross(&c));
        force[i] = a_com * body.mass_kg;
        let iw = body.inertia_com_kg_m2 * w;
        moment[i] = body.inertia_com_kg_m2 * wd + w.cross(&iw);
    }
    let mut tau = JointVector::zeros();
    let mut f = Vector3::zeros();
    let mut n = Vector3::zeros();
    for i in (0..7).rev() {
        let c = links[i].com_m;
        let (f_child, n_child) = if i < 6 {
            let r = k.local_r[i + 1];
            let p = k.local_p[i + 1];
            let fc = r * f;
            (fc, r * n + p.cross(&fc))
        } else {
            (Vector3::zeros(), Vector3::zeros())
        };
        f = force[i] + f_child;
        n = moment[i] + n_child + c.cross(&force[i]);
        tau[i] = n.z;
    }
    tau
}

/// Mass matrix by composite rigid bodies in the base frame: the column of
/// joint i is the wrench needed to give the bodies beyond joint i a unit
/// angular acceleration about its axis, projected on every joint axis j <= i.
pub(crate) fn mass_matrix(links: &[RigidBodyInertia; 7], k: &Kinematics) -> MassMatrix {
    let mut m = MassMatrix::zeros();
    let mut axes = [Vector3::zeros(); 7];
    let mut origins = [Vector3::zeros(); 7];
    for i in 0..7 {
        let (r, o) = k.link(i);
        axes[i] = r.column(2).into();
        origins[i] = o;
    }
    // Composite body of links i..7, about the base origin: mass, first
    // moment h = sum m c, rotational inertia I_O.
    let mut mass = 0.0;
    let mut first_moment = Vector3::zeros();
    let mut inertia_o = Matrix3::zeros();
    for i in (0..7).rev() {
        let (r, o) = k.link(i);
        let body = &links[i];
        let c = o + r * body.com_m;
        let sc = skew(&c);
        mass += body.mass_kg;
        first_moment += c * body.mass_kg;
        // Parallel axis: I_O = I_com - m [c]x [c]x.
        inertia_o += r * body.inertia_com_kg_m2 * r.transpose() - sc * sc * body.mass_kg;
        // A unit angular acceleration about axis z_i through o_i (from rest)
        // is the spatial acceleration (z_i, o_i x z_i) at the origin; the
        // composite's wrench about the origin is then
        // f = z x (h - m o),  n_O = I_O z + h x (o x z).
        let zi = axes[i];
        let oi = origins[i];
        let f = zi.cross(&(first_moment - oi * mass));
        let n_o = inertia_o * zi + first_moment.cross(&oi.cross(&zi));
        for j in 0..=i {
            // Joint j transmits that wrench; its torque is the moment about
            // o_j (n_O - o_j x f) along z_j.
            let val = axes[j].dot(&(n_o - origins[j].cross(&f)));
            m[(j, i)] = val;
            m[(i, j)] = val;
        }
    }
    m
}
