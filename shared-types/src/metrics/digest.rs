//! The trajectory digest: a hash of every frame's state, so two runs compare bit for bit.

/// Running digest over the bits of each frame's state.
#[derive(Debug, Clone, Default)]
pub struct TrajectoryDigest(blake3::Hasher);

impl TrajectoryDigest {
    /// Adds one frame's state.
    pub fn update(&mut self, state: &[f64]) {
        for v in state {
            self.0.update(&v.to_bits().to_le_bytes());
        }
    }

    /// The hex digest so far.
    pub fn hex(&self) -> String {
        self.0.finalize().to_hex().to_string()
    }
}
