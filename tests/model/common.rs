//! Helpers shared by the model tests: a small RNG, reference poses, the setup model.

use nalgebra::{Matrix3, Rotation3, Vector3};

/// xorshift64*: deterministic test inputs without a dependency.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in [lo, hi).
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let r = (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64;
        lo + (hi - lo) * r
    }
    pub fn vector(&mut self, scale: f64) -> Vector3<f64> {
        Vector3::new(
            self.uniform(-scale, scale),
            self.uniform(-scale, scale),
            self.uniform(-scale, scale),
        )
    }
    pub fn rotation(&mut self) -> Matrix3<f64> {
        Rotation3::new(self.vector(3.0)).into_inner()
    }
}

/// Start poses of the paper: q_O1, and O2/O3 with q5 (index 4) = ±π/2.
pub fn start_pose(orientation: usize) -> [f64; 7] {
    use std::f64::consts::PI;
    let q5 = match orientation {
        1 => 0.0,
        2 => PI / 2.0,
        3 => -PI / 2.0,
        _ => panic!("orientation must be 1, 2 or 3"),
    };
    [
        -PI / 2.0,
        -PI / 6.0,
        0.0,
        -2.0 * PI / 3.0,
        q5,
        PI / 2.0,
        PI / 4.0,
    ]
}

/// R_b of `pendulum_rod` at q_O1..q_O3 from the Pinocchio reference file.
pub fn reference_rotation(orientation: usize) -> Matrix3<f64> {
    let path = crate::data::pinocchio_kinematics();
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let json: serde_json::Value = serde_json::from_str(&text).expect("reference JSON parses");
    let name = format!("q_O{orientation}");
    let case = json["cases"]
        .as_array()
        .expect("cases array")
        .iter()
        .find(|c| c["name"] == name.as_str())
        .unwrap_or_else(|| panic!("case {name} missing"));
    let q: Vec<f64> = case["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (a, b) in q.iter().zip(start_pose(orientation)) {
        assert!(
            (a - b).abs() < 1e-12,
            "reference pose {name} differs from the paper's"
        );
    }
    let rows = case["frames"]["pendulum_rod"]["rotation"]
        .as_array()
        .unwrap();
    Matrix3::from_fn(|i, j| rows[i][j].as_f64().unwrap())
}

/// The setup model on the authors' URDF: base `panda_link0`, beam frame `pendulum_rod`.
pub fn setup_model(
    params: beam_handling::model::BeamParams,
    variant: beam_handling::model::BeamAcceleration,
) -> beam_handling::model::SetupModel {
    use beam_handling::model::{Pendulum, SetupModel};
    let urdf = crate::data::authors_urdf();
    let chain =
        beam_handling::kinematics::Chain::from_urdf_file(&urdf, "panda_link0", "pendulum_rod")
            .expect("authors' URDF loads");
    SetupModel::new(chain, Pendulum::new(params, variant).unwrap()).unwrap()
}
