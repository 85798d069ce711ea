//! The blade as a rapier body: a kinematic thin box that takes part in the
//! side contacts only while its edge is below the top of a piece near it,
//! so it pushes pieces sideways, and the force they push back with.

use rapier2d::prelude::{Pose, SharedShape, Vector};

use super::piece_state::piece_groups;
use super::{BladeContact, BladeState, BoardWorld};

impl BoardWorld {
    /// Place the blade's kinematic body, or take it out of the contacts.
    pub(super) fn update_blade_body(&mut self, blade: Option<&BladeState>) {
        let want = blade.is_some() && self.states.iter().any(|s| s.want_blade_contact);
        match blade {
            Some(b) if want => {
                let pose = Pose::new(
                    Vector::new(
                        b.edge_centre_board_m[0] as f32,
                        b.edge_centre_board_m[1] as f32,
                    ),
                    b.yaw_rad as f32,
                );
                if let Some(col) = self.physics.colliders.get_mut(self.blade_collider) {
                    if (b.length_m, b.thickness_m) != self.blade_dims_m {
                        col.set_shape(SharedShape::cuboid(
                            (0.5 * b.length_m) as f32,
                            (0.5 * b.thickness_m) as f32,
                        ));
                        self.blade_dims_m = (b.length_m, b.thickness_m);
                    }
                    if !self.blade_enabled {
                        col.set_enabled(true);
                    }
                }
                if let Some(body) = self.physics.bodies.get_mut(self.blade_body) {
                    if !self.blade_enabled {
                        // Appearing: teleport, no sweep from wherever it was.
                        body.set_position(pose, true);
                    }
                    body.set_next_kinematic_position(pose);
                }
                self.blade_enabled = true;
            }
            _ => {
                if self.blade_enabled
                    && let Some(col) = self.physics.colliders.get_mut(self.blade_collider)
                {
                    col.set_enabled(false);
                }
                self.blade_enabled = false;
            }
        }
    }

    /// Switch each piece's blade contacts to what the pass wanted.
    pub(super) fn update_contact_groups(&mut self) {
        for st in &mut self.states {
            if st.want_blade_contact != st.blade_contact {
                if let Some(col) = self.physics.colliders.get_mut(st.collider) {
                    col.set_collision_groups(piece_groups(st.want_blade_contact));
                }
                st.blade_contact = st.want_blade_contact;
            }
        }
    }

    /// Sideways force of the pieces on the blade, from rapier's contact
    /// impulses of the last step; a push on a stuck group frees it.
    pub(super) fn read_blade_contacts(&mut self, dt_s: f64, out: &mut BladeContact) {
        let mut fx = 0.0;
        let mut fy = 0.0;
        let mut pushed: Vec<u32> = Vec::new();
        let threshold = self.config.failure_modes.disturb_push_force_n;
        for pair in self
            .physics
            .narrow_phase
            .contact_pairs_with(self.blade_collider)
        {
            let imp = pair.total_impulse();
            // The impulse acts on collider2 along the normal; the blade gets the opposite if it is collider1.
            let (on_blade, other) = if pair.collider1 == self.blade_collider {
                (-imp, pair.collider2)
            } else {
                (imp, pair.collider1)
            };
            let f = [f64::from(on_blade.x) / dt_s, f64::from(on_blade.y) / dt_s];
            fx += f[0];
            fy += f[1];
            if f[0].hypot(f[1]) > threshold
                && let Some(i) = self.states.iter().position(|s| s.collider == other)
                && let Some(g) = self.pieces[i].stuck_group
                && !pushed.contains(&g)
            {
                pushed.push(g);
            }
        }
        out.force_on_blade_board_n[0] += fx;
        out.force_on_blade_board_n[1] += fy;
        for g in pushed {
            self.separate_group(g, false, out);
        }
    }
}
