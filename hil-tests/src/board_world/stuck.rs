//! Stuck groups: the children of a cut that stayed stuck together (one rigid
//! body, several colliders), "the gap" where they were cut, and what frees
//! them (the blade back into the gap, the blade turning beside them, a push).

use rapier2d::prelude::{RigidBodyBuilder, Vector};

use super::friction::slide_speed_m_s;
use super::geometry::{
    dot, line_angle_between, rotate, segment_polygon_distance, transform_polygon,
};
use super::piece_state::Relation;
use super::{Action, BladeContact, BladeState, BoardWorld, SETTLE_STEPS, to_pose};

/// A stuck group's cut line counts as "the gap" within this distance, metres, and angle.
const GAP_DISTANCE_M: f64 = 0.003;
const GAP_ANGLE_RAD: f64 = 15.0 * core::f64::consts::PI / 180.0;

/// A group of pieces stuck together: they share one rigid body; the lines
/// where they were cut, in their (common) local frame, mark "the gap".
#[derive(Debug, Clone, Default)]
pub(super) struct StuckGroup {
    pub(super) lines_local: Vec<([f64; 2], f64)>,
}

impl StuckGroup {
    /// Whether a blade line through local point `c_local` at local angle
    /// `a_local` runs along one of the group's cuts.
    pub(super) fn has_gap_at(&self, c_local: [f64; 2], a_local: f64) -> bool {
        self.lines_local.iter().any(|&(p, ang)| {
            line_angle_between(ang, a_local) <= GAP_ANGLE_RAD
                && dot(
                    [c_local[0] - p[0], c_local[1] - p[1]],
                    [-ang.sin(), ang.cos()],
                )
                .abs()
                    <= GAP_DISTANCE_M
        })
    }
}

impl BoardWorld {
    /// A blade turning with its edge down in or next to a stuck group shakes it apart.
    pub(super) fn disturb_by_rotation(&mut self, b: &BladeState, actions: &mut Vec<Action>) {
        let z = b.edge_centre_board_m[2];
        let half_len = 0.5 * b.length_m;
        let reach = 0.5 * b.thickness_m + self.config.failure_modes.disturb_reach_m;
        let (s, c) = b.yaw_rad.sin_cos();
        let seg_a = [
            b.edge_centre_board_m[0] - half_len * c,
            b.edge_centre_board_m[1] - half_len * s,
        ];
        let seg_b = [
            b.edge_centre_board_m[0] + half_len * c,
            b.edge_centre_board_m[1] + half_len * s,
        ];
        for &g in self.groups.keys() {
            let hit = self.pieces.iter().zip(&self.states).any(|(p, st)| {
                p.stuck_group == Some(g) && z < st.height_m && {
                    let fp = transform_polygon(&st.footprint_local_m, p.pose_board);
                    segment_polygon_distance(&fp, seg_a, seg_b).0 <= reach
                }
            });
            if hit {
                actions.push(Action::Separate {
                    group: g,
                    exclude_touching: true,
                });
            }
        }
    }

    /// Free the pieces of a stuck group: each gets its own body and slides
    /// a few millimetres away from the group's centre.
    pub(super) fn separate_group(
        &mut self,
        g: u32,
        exclude_touching: bool,
        out: &mut BladeContact,
    ) {
        let members: Vec<usize> = (0..self.pieces.len())
            .filter(|&i| self.pieces[i].stuck_group == Some(g))
            .collect();
        self.groups.remove(&g);
        let Some(&first) = members.first() else {
            return;
        };
        let old_body = self.states[first].body;
        let pose = self.pieces[first].pose_board;
        let (lin, ang) = self
            .physics
            .bodies
            .get(old_body)
            .map_or((Vector::ZERO, 0.0), |b| (b.linvel(), b.angvel()));
        let total_area: f64 = members.iter().map(|&i| self.states[i].area_m2).sum();
        let mut gc = [0.0, 0.0];
        for &i in &members {
            let (c, a) = (self.states[i].centroid_local_m, self.states[i].area_m2);
            gc[0] += c[0] * a / total_area.max(1e-12);
            gc[1] += c[1] * a / total_area.max(1e-12);
        }
        let fm = self.config.failure_modes;
        for &i in &members {
            let mu = self.config.friction_mu_for(self.pieces[i].shape.food);
            let speed = slide_speed_m_s(mu, self.config.gravity_m_s2, fm.disturb_separation_m);
            let c = self.states[i].centroid_local_m;
            let (dx, dy) = (c[0] - gc[0], c[1] - gc[1]);
            let n = dx.hypot(dy).max(1e-9);
            let d = rotate(pose[2], [dx / n, dy / n]);
            let v = Vector::new(lin.x + (d[0] * speed) as f32, lin.y + (d[1] * speed) as f32);
            let body = self.physics.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(to_pose(pose))
                    .linvel(v)
                    .angvel(ang),
            );
            self.physics.colliders.set_parent(
                self.states[i].collider,
                Some(body),
                &mut self.physics.bodies,
            );
            self.states[i].body = body;
            self.pieces[i].stuck_group = None;
            if exclude_touching {
                self.states[i].relation = Relation::Passing;
                self.states[i].want_blade_contact = false;
            }
        }
        self.physics.remove_body(old_body);
        out.separated_groups.push(g);
        self.settle_steps = SETTLE_STEPS;
    }
}
