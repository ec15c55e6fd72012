//! Self-organizing map: the grid of model vectors, its trainers and its quality figures.

/// A trained (or initial) map: `nx × ny` nodes, node id = `y * nx + x`, each a model vector
/// of `dim` floats stored contiguously in `nodes` (node-major).
#[derive(Debug, Clone, PartialEq)]
pub struct Map {
    pub nx: usize,
    pub ny: usize,
    pub dim: usize,
    pub nodes: Vec<f32>,
}

impl Map {
    /// The model vector of node `id`.
    pub fn node(&self, id: usize) -> &[f32] {
        &self.nodes[id * self.dim..(id + 1) * self.dim]
    }

    /// Number of nodes.
    pub fn len(&self) -> usize {
        self.nx * self.ny
    }

    /// True for a map without nodes.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}
