//! Checks of the Panda model against known values and against itself
//! (independent code paths: CRBA vs RNEA, Jacobian vs finite differences,
//! gravity vs the gradient of potential energy, energy conservation).

use nalgebra::{SVector, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robochop_shared::limits::{Q_HOME_RAD, Q_MAX_RAD, Q_MIN_RAD};
use robochop_shared::model::{BladeDimensions, Frame, JointVector, PandaModel, Tool};

fn random_q(rng: &mut ChaCha8Rng) -> [f64; 7] {
    let mut q = [0.0; 7];
    for i in 0..7 {
        q[i] = rng.random_range(Q_MIN_RAD[i]..Q_MAX_RAD[i]);
    }
    q
}

fn random_vec(rng: &mut ChaCha8Rng, scale: f64) -> [f64; 7] {
    let mut v = [0.0; 7];
    for x in &mut v {
        *x = rng.random_range(-scale..scale);
    }
    v
}

fn blade_model() -> PandaModel {
    PandaModel::with_tool(Tool::blade(&BladeDimensions::default()))
}

#[test]
fn zero_configuration_flange_pose() {
    let m = PandaModel::nominal();
    let p = m.pose(Frame::Flange, &[0.0; 7]);
    let t = p.translation.vector;
    assert!((t - Vector3::new(0.088, 0.0, 0.926)).norm() < 1e-12, "{t}");
    // Flange z points straight down at q = 0, x along base x.
    let r = p.rotation.to_rotation_matrix();
    let expected = nalgebra::Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
    assert!((r.matrix() - expected).norm() < 1e-12, "{r}");
    // No tool: the end effector is the flange.
    assert_eq!(m.pose(Frame::EndEffector, &[0.0; 7]), p);
    let j1 = m.pose(Frame::Joint1, &[0.0; 7]).translation.vector;
    assert!((j1 - Vector3::new(0.0, 0.0, 0.333)).norm() < 1e-12);
}

#[test]
fn home_pose_flange_position() {
    // libfranka's example start pose (0, -pi/4, 0, -3pi/4, 0, pi/2, pi/4) puts
    // the hand's TCP, 0.1034 m beyond the flange, at about (0.307, 0, 0.487):
    // the flange is at about (0.307, 0, 0.590).
    use core::f64::consts::{FRAC_PI_2, FRAC_PI_4};
    let q = [
        0.0,
        -FRAC_PI_4,
        0.0,
        -3.0 * FRAC_PI_4,
        0.0,
        FRAC_PI_2,
        FRAC_PI_4,
    ];
    let t = PandaModel::nominal()
        .pose(Frame::Flange, &q)
        .translation
        .vector;
    assert!((t - Vector3::new(0.3069, 0.0, 0.5903)).norm() < 1e-3, "{t}");
}

#[test]
fn blade_tcp_hangs_below_the_flange() {
    let m = blade_model();
    let q = Q_HOME_RAD;
    let f = m.pose(Frame::Flange, &q);
    let e = m.pose(Frame::EndEffector, &q);
    let d = e.translation.vector - f.translation.vector;
    assert!((d - Vector3::new(0.0, 0.0, -0.15)).norm() < 1e-3, "{d}");
}

#[test]
fn jacobian_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let m = blade_model();
    let h = 1e-6;
    for _ in 0..20 {
        let q = random_q(&mut rng);
        for frame in [
            Frame::Joint3,
            Frame::Joint6,
            Frame::Flange,
            Frame::EndEffector,
        ] {
            let j = m.zero_jacobian(frame, &q);
            let p0 = m.pose(frame, &q);
            for i in 0..7 {
                let mut qp = q;
                qp[i] += h;
                let mut qm = q;
                qm[i] -= h;
                let pp = m.pose(frame, &qp);
                let pm = m.pose(frame, &qm);
                let v = (pp.translation.vector - pm.translation.vector) / (2.0 * h);
                // Angular velocity from the rotation change, in the base frame.
                let dr: UnitQuaternion<f64> = pp.rotation * pm.rotation.inverse();
                let w = dr.scaled_axis() / (2.0 * h);
                for r in 0..3 {
                    assert!(
                        (j[(r, i)] - v[r]).abs() < 1e-6,
                        "{frame:?} v col {i}: {} vs {}",
                        j[(r, i)],
                        v[r]
                    );
                    assert!((j[(3 + r, i)] - w[r]).abs() < 1e-6, "{frame:?} w col {i}");
                }
                let _ = p0;
            }
        }
    }
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let m = blade_model();
    for _ in 0..50 {
        let q = random_q(&mut rng);
        let mm = m.mass(&q);
        assert!((mm - mm.transpose()).norm() < 1e-12);
        let eig = mm.symmetric_eigenvalues();
        assert!(eig.min() > 1e-4, "smallest eigenvalue {}", eig.min());
    }
}

#[test]
fn rnea_equals_mass_times_acceleration_plus_bias() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let m = blade_model();
    for _ in 0..50 {
        let q = random_q(&mut rng);
        let dq = random_vec(&mut rng, 2.0);
        let ddq = random_vec(&mut rng, 10.0);
        let tau = m.inverse_dynamics(&q, &dq, &ddq);
        let expected = m.mass(&q) * JointVector::from(ddq) + m.coriolis(&q, &dq) + m.gravity(&q);
        assert!(
            (tau - expected).norm() < 1e-9,
            "{}",
            (tau - expected).norm()
        );
    }
}

#[test]
fn coriolis_is_quadratic_and_vanishes_at_rest() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let m = blade_model();
    let q = random_q(&mut rng);
    let dq = random_vec(&mut rng, 1.5);
    assert!(m.coriolis(&q, &[0.0; 7]).norm() < 1e-15);
    let c1 = m.coriolis(&q, &dq);
    let dq2: [f64; 7] = (JointVector::from(dq) * 2.0).into();
    assert!((m.coriolis(&q, &dq2) - c1 * 4.0).norm() < 1e-9);
    assert!(c1.norm() > 1e-3, "moving arm has Coriolis torques");
}

#[test]
fn gravity_is_the_gradient_of_potential_energy() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let m = blade_model();
    let h = 1e-6;
    for _ in 0..20 {
        let q = random_q(&mut rng);
        let g = m.gravity(&q);
        for i in 0..7 {
            let mut qp = q;
            qp[i] += h;
            let mut qm = q;
            qm[i] -= h;
            let dv = (m.potential_energy_j(&qp) - m.potential_energy_j(&qm)) / (2.0 * h);
            assert!((g[i] - dv).abs() < 1e-5, "joint {i}: {} vs {dv}", g[i]);
        }
    }
    // The first joint's axis is vertical: gravity never loads it.
    assert!(m.gravity(&Q_HOME_RAD)[0].abs() < 1e-12);
}

#[test]
fn kinetic_energy_rate_matches_power() {
    // d/dt (0.5 dq^T M dq) = dq^T (tau - g) for the motion tau produces.
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let m = blade_model();
    let q0 = random_q(&mut rng);
    let dq0 = random_vec(&mut rng, 1.0);
    let tau = JointVector::from(random_vec(&mut rng, 5.0));
    let accel = |q: &[f64; 7], dq: &[f64; 7]| -> JointVector {
        let rhs = tau - m.coriolis(q, dq) - m.gravity(q);
        m.mass(q)
            .cholesky()
            .expect("M is positive definite")
            .solve(&rhs)
    };
    let h = 1e-5;
    let state_at = |t: f64| -> ([f64; 7], [f64; 7]) {
        // One RK4 step of length t from the initial state.
        let (q, dq) = (JointVector::from(q0), JointVector::from(dq0));
        let k1v = accel(&q.into(), &dq.into());
        let (q2, dq2) = (q + dq * (t / 2.0), dq + k1v * (t / 2.0));
        let k2v = accel(&q2.into(), &dq2.into());
        let (q3, dq3) = (q + dq2 * (t / 2.0), dq + k2v * (t / 2.0));
        let k3v = accel(&q3.into(), &dq3.into());
        let (q4, dq4) = (q + dq3 * t, dq + k3v * t);
        let k4v = accel(&q4.into(), &dq4.into());
        let qn = q + (dq + dq2 * 2.0 + dq3 * 2.0 + dq4) * (t / 6.0);
        let dqn = dq + (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (t / 6.0);
        (qn.into(), dqn.into())
    };
    let (qp, dqp) = state_at(h);
    let (qm, dqm) = state_at(-h);
    let rate = (m.kinetic_energy_j(&qp, &dqp) - m.kinetic_energy_j(&qm, &dqm)) / (2.0 * h);
    let power = JointVector::from(dq0).dot(&(tau - m.gravity(&q0)));
    assert!(
        (rate - power).abs() < 1e-5 * power.abs().max(1.0),
        "{rate} vs {power}"
    );
}

#[test]
fn free_fall_conserves_energy() {
    // Unactuated, undamped chain under gravity: kinetic + potential energy
    // stays constant (this fails if the Coriolis terms are wrong).
    let m = blade_model();
    let mut q = JointVector::from(Q_HOME_RAD);
    let mut dq = JointVector::from([0.3, -0.2, 0.4, 0.1, -0.5, 0.3, 0.6]);
    let energy = |q: &JointVector, dq: &JointVector| {
        let (qa, dqa): ([f64; 7], [f64; 7]) = ((*q).into(), (*dq).into());
        m.kinetic_energy_j(&qa, &dqa) + m.potential_energy_j(&qa)
    };
    let accel = |q: &JointVector, dq: &JointVector| -> JointVector {
        let (qa, dqa): ([f64; 7], [f64; 7]) = ((*q).into(), (*dq).into());
        let rhs = -m.coriolis(&qa, &dqa) - m.gravity(&qa);
        m.mass(&qa)
            .cholesky()
            .expect("positive definite")
            .solve(&rhs)
    };
    let e0 = energy(&q, &dq);
    let dt = 2e-4;
    for _ in 0..2500 {
        let k1q = dq;
        let k1v = accel(&q, &dq);
        let k2q = dq + k1v * (dt / 2.0);
        let k2v = accel(&(q + k1q * (dt / 2.0)), &k2q);
        let k3q = dq + k2v * (dt / 2.0);
        let k3v = accel(&(q + k2q * (dt / 2.0)), &k3q);
        let k4q = dq + k3v * dt;
        let k4v = accel(&(q + k3q * dt), &k4q);
        q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (dt / 6.0);
        dq += (k1v + k2v * 2.0 + k3v * 2.0 + k4v) * (dt / 6.0);
    }
    let e1 = energy(&q, &dq);
    let moved: SVector<f64, 7> = q - JointVector::from(Q_HOME_RAD);
    assert!(moved.norm() > 0.1, "the arm fell");
    assert!(
        (e1 - e0).abs() < 1e-6 * e0.abs().max(1.0),
        "energy drift {} J",
        e1 - e0
    );
}

#[test]
fn tool_shifts_gravity_as_its_mass_says() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let dim = BladeDimensions::default();
    let tool = Tool::blade(&dim);
    let bare = PandaModel::nominal();
    let with = PandaModel::with_tool(tool);
    for _ in 0..20 {
        let q = random_q(&mut rng);
        let delta = with.gravity(&q) - bare.gravity(&q);
        // The tool's weight acts at its centre of mass: tau = J_com^T (0, 0, m g).
        let flange = bare.pose(Frame::Flange, &q);
        let com = flange * nalgebra::Point3::from(tool.com_flange_m);
        let jf = bare.zero_jacobian(Frame::Flange, &q);
        let r = com.coords - flange.translation.vector;
        let weight = Vector3::new(0.0, 0.0, tool.mass_kg * 9.81);
        for i in 0..7 {
            let v: Vector3<f64> = jf.fixed_view::<3, 1>(0, i).into_owned();
            let w: Vector3<f64> = jf.fixed_view::<3, 1>(3, i).into_owned();
            let jcom = v + w.cross(&r);
            assert!((delta[i] - jcom.dot(&weight)).abs() < 1e-9, "joint {i}");
        }
        // And the heavier arm needs more torque somewhere.
        assert!(delta.norm() > 0.01);
    }
}

#[test]
fn scaled_masses_scale_gravity() {
    let m = PandaModel::nominal();
    let heavy = m.with_scaled_link_masses(&[1.1; 7]);
    let q = Q_HOME_RAD;
    assert!((heavy.gravity(&q) - m.gravity(&q) * 1.1).norm() < 1e-9);
}

#[test]
fn update_matches_individual_queries() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let m = blade_model();
    let q = random_q(&mut rng);
    let dq = random_vec(&mut rng, 1.0);
    let u = m.update(&q, &dq);
    assert_eq!(u.o_t_ee, m.pose(Frame::EndEffector, &q));
    assert!((u.zero_jacobian_ee - m.zero_jacobian(Frame::EndEffector, &q)).norm() < 1e-15);
    assert!((u.mass - m.mass(&q)).norm() < 1e-15);
    assert!((u.coriolis_nm - m.coriolis(&q, &dq)).norm() < 1e-15);
    assert!((u.gravity_nm - m.gravity(&q)).norm() < 1e-15);
    let cm = m.pose_column_major(Frame::EndEffector, &q);
    assert!((cm[12] - u.o_t_ee.translation.vector.x).abs() < 1e-15 && cm[15] == 1.0);
}
