//! Prints the model's numbers for joint states read from stdin, one JSON
//! object per line, so an independent engine can be held against them
//! (`tools/checks/model_vs_mujoco.py`).
//!
//! Input lines: `tool q1..q7 dq1..dq7` (tool = 0 for none, 1 for the blade).

use std::io::BufRead;

use robochop_shared::model::{BladeDimensions, Frame, PandaModel, Tool};

fn main() {
    let bare = PandaModel::nominal();
    let blade = PandaModel::with_tool(Tool::blade(&BladeDimensions::default()));
    for (n, line) in std::io::stdin().lock().lines().enumerate() {
        let Ok(line) = line else { break };
        let v: Vec<f64> = line
            .split_whitespace()
            .filter_map(|t| t.parse().ok())
            .collect();
        if v.len() != 15 {
            eprintln!("line {}: expected 15 numbers, got {}", n + 1, v.len());
            std::process::exit(2);
        }
        let m = if v[0] == 0.0 { &bare } else { &blade };
        let mut q = [0.0; 7];
        let mut dq = [0.0; 7];
        q.copy_from_slice(&v[1..8]);
        dq.copy_from_slice(&v[8..15]);
        let pose = m.pose(Frame::EndEffector, &q);
        let j = m.zero_jacobian(Frame::EndEffector, &q);
        let mass = m.mass(&q);
        let c = m.coriolis(&q, &dq);
        let g = m.gravity(&q);
        let row = |k: usize| (0..7).map(|i| j[(k, i)]).collect::<Vec<_>>();
        println!(
            "{{\"ee_pos\": {:?}, \"ee_quat_wxyz\": {:?}, \"jac\": {:?}, \"mass\": {:?}, \"coriolis\": {:?}, \"gravity\": {:?}}}",
            pose.translation.vector.as_slice(),
            [
                pose.rotation.w,
                pose.rotation.i,
                pose.rotation.j,
                pose.rotation.k
            ],
            (0..6).map(row).collect::<Vec<_>>(),
            (0..7)
                .map(|r| (0..7).map(|c| mass[(r, c)]).collect::<Vec<_>>())
                .collect::<Vec<_>>(),
            c.as_slice(),
            g.as_slice(),
        );
    }
}
