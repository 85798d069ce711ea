//! The split of a piece along the blade line: two children with new ids in
//! the parent's place, either stuck together (one body, a new or grown
//! stuck group) or each on its own body sliding a little apart.

use rand::Rng;
use rapier2d::prelude::{RigidBodyBuilder, RigidBodyHandle, Vector};

use super::friction::slide_speed_m_s;
use super::geometry::{dot, rotate};
use super::piece_state::{PieceState, Relation};
use super::{BoardWorld, CutEvent, Piece, PieceId, SETTLE_STEPS, to_pose};
use crate::produce::{PieceShape, polygon_centroid};

/// The line a piece is cut along, in its local frame.
#[derive(Debug, Clone, Copy)]
struct CutLine {
    point_local: [f64; 2],
    angle_local: f64,
}

impl BoardWorld {
    /// Cut piece `index` along a local line; returns the event.
    pub(super) fn split(
        &mut self,
        index: usize,
        point_local: [f64; 2],
        angle_local: f64,
    ) -> Option<CutEvent> {
        let parent = self.pieces.get(index)?.clone();
        let (sa, sb) = parent.shape.split(point_local, angle_local)?;
        let line = CutLine {
            point_local,
            angle_local,
        };
        let fm = self.config.failure_modes;
        let stuck = fm.stuck_probability > 0.0 && self.rng.random::<f64>() < fm.stuck_probability;
        let pstate = self.states[index].clone();
        let (lin, ang) = self
            .physics
            .bodies
            .get(pstate.body)
            .map_or((Vector::ZERO, 0.0), |b| (b.linvel(), b.angvel()));
        self.physics.remove_collider(pstate.collider);
        let ids = [PieceId(self.next_piece_id), PieceId(self.next_piece_id + 1)];
        self.next_piece_id += 2;
        let (group, bodies) = if stuck {
            (Some(self.stick(&parent, line)), [pstate.body; 2])
        } else {
            let bodies = self.push_apart(&parent, [&sa, &sb], line, (lin, ang));
            self.leave_parent_body(index, &parent, pstate.body);
            (None, bodies)
        };
        let (p0, s0, p1, s1) = self.children(&parent, [sa, sb], ids, bodies, group);
        self.pieces[index] = p0;
        self.states[index] = s0;
        self.pieces.insert(index + 1, p1);
        self.states.insert(index + 1, s1);
        self.settle_steps = SETTLE_STEPS;
        Some(CutEvent {
            parent: parent.id,
            children: ids,
            stuck,
            rolled: false,
        })
    }

    /// The children stay stuck: the parent's group (or a new one) gains the
    /// cut line as a gap. Returns the group.
    fn stick(&mut self, parent: &Piece, line: CutLine) -> u32 {
        let g = parent.stuck_group.unwrap_or_else(|| {
            self.next_group_id += 1;
            self.next_group_id - 1
        });
        self.groups
            .entry(g)
            .or_default()
            .lines_local
            .push((line.point_local, line.angle_local));
        g
    }

    /// A body per child, each moving with the parent plus a push away from
    /// the cut line, enough to slide `cutting.separation_m` apart.
    fn push_apart(
        &mut self,
        parent: &Piece,
        shapes: [&PieceShape; 2],
        line: CutLine,
        (lin, ang): (Vector, f32),
    ) -> [RigidBodyHandle; 2] {
        let CutLine {
            point_local,
            angle_local,
        } = line;
        let normal_local = [-angle_local.sin(), angle_local.cos()];
        let mu = self.config.friction_mu_for(parent.shape.food);
        let speed = slide_speed_m_s(
            mu,
            self.config.gravity_m_s2,
            self.config.cutting.separation_m,
        );
        let pose = parent.pose_board;
        shapes.map(|shape| {
            let c = polygon_centroid(&shape.footprint_local_m());
            let side = if dot([c[0] - point_local[0], c[1] - point_local[1]], normal_local) >= 0.0 {
                1.0
            } else {
                -1.0
            };
            let d = rotate(pose[2], [normal_local[0] * side, normal_local[1] * side]);
            let v = Vector::new(lin.x + (d[0] * speed) as f32, lin.y + (d[1] * speed) as f32);
            self.physics.insert_body(
                RigidBodyBuilder::dynamic()
                    .pose(to_pose(pose))
                    .linvel(v)
                    .angvel(ang),
            )
        })
    }

    /// After a cut that came apart: the parent's body goes once it holds no
    /// collider; if it still holds a stuck group's others, that group stays
    /// stuck only if two or more remain.
    fn leave_parent_body(&mut self, index: usize, parent: &Piece, body: RigidBodyHandle) {
        let left = self
            .physics
            .bodies
            .get(body)
            .map_or(0, |b| b.colliders().len());
        if left == 0 {
            self.physics.remove_body(body);
        } else if let Some(g) = parent.stuck_group {
            let members: Vec<usize> = (0..self.pieces.len())
                .filter(|&j| j != index && self.pieces[j].stuck_group == Some(g))
                .collect();
            if members.len() < 2 {
                for j in members {
                    self.pieces[j].stuck_group = None;
                }
                self.groups.remove(&g);
            }
        }
    }

    /// The two children, on their bodies, the blade passing through them.
    fn children(
        &mut self,
        parent: &Piece,
        shapes: [PieceShape; 2],
        ids: [PieceId; 2],
        bodies: [RigidBodyHandle; 2],
        group: Option<u32>,
    ) -> (Piece, PieceState, Piece, PieceState) {
        let [sa, sb] = shapes;
        let mut child = |shape: PieceShape, k: usize| {
            let mut st = self.make_state(&shape, bodies[k], ids[k], false);
            st.relation = Relation::Passing;
            let piece = Piece {
                id: ids[k],
                shape,
                pose_board: parent.pose_board,
                velocity_board: parent.velocity_board,
                stuck_group: group,
            };
            (piece, st)
        };
        let (p0, s0) = child(sa, 0);
        let (p1, s1) = child(sb, 1);
        (p0, s0, p1, s1)
    }
}
