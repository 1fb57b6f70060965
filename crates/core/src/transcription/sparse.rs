//! Triplet collection for the constraint matrix. Clarabel's `CscMatrix::new_from_triplets`
//! does the conversion; this only keeps rows numbered per constraint group.

#[derive(Debug, Default, Clone)]
pub struct Triplets {
    pub rows: Vec<usize>,
    pub cols: Vec<usize>,
    pub vals: Vec<f64>,
}

impl Triplets {
    pub fn with_capacity(n: usize) -> Self {
        Triplets {
            rows: Vec::with_capacity(n),
            cols: Vec::with_capacity(n),
            vals: Vec::with_capacity(n),
        }
    }

    #[inline]
    pub fn push(&mut self, row: usize, col: usize, val: f64) {
        if val != 0.0 {
            self.rows.push(row);
            self.cols.push(col);
            self.vals.push(val);
        }
    }

    /// Adds `m` (row-major 3x3) at (row, col).
    pub fn push_block3(&mut self, row: usize, col: usize, m: &nalgebra::Matrix3<f64>) {
        for r in 0..3 {
            for c in 0..3 {
                self.push(row + r, col + c, m[(r, c)]);
            }
        }
    }

    pub fn push_identity3(&mut self, row: usize, col: usize, scale: f64) {
        for k in 0..3 {
            self.push(row + k, col + k, scale);
        }
    }

    pub fn len(&self) -> usize {
        self.vals.len()
    }

    pub fn is_empty(&self) -> bool {
        self.vals.is_empty()
    }
}
