//! Triplet collection for the constraint matrix, and its conversion to CSC.

use clarabel::algebra::CscMatrix;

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

/// The CSC matrix of the triplets (m x n): entries sorted by column, then row, repeated
/// entries summed in the order given. The matrix Clarabel's
/// `CscMatrix::new_from_triplets` builds, bit for bit, in linear time: that one sorts
/// a permutation by comparison (O(nnz log nnz)), which was most of the transcription of
/// a plan, paid again at every replan. Two stable counting sorts (by row, then by
/// column) give the same order in O(nnz + m + n); written here because neither Clarabel
/// nor nalgebra offers it for Clarabel's matrix type.
pub fn csc_from_triplets(
    m: usize,
    n: usize,
    rows: &[usize],
    cols: &[usize],
    vals: &[f64],
) -> CscMatrix<f64> {
    assert!(rows.len() == cols.len() && cols.len() == vals.len());
    let nnz = vals.len();
    let starts = |index: &[usize], len: usize| {
        let mut ptr = vec![0usize; len + 1];
        for &i in index {
            ptr[i + 1] += 1;
        }
        for i in 0..len {
            ptr[i + 1] += ptr[i];
        }
        ptr
    };
    let mut by_row = vec![0usize; nnz];
    let mut next = starts(rows, m);
    for (k, &r) in rows.iter().enumerate() {
        by_row[next[r]] = k;
        next[r] += 1;
    }
    let mut colptr = starts(cols, n);
    let mut next = colptr.clone();
    let (mut rowval, mut nzval) = (vec![0usize; nnz], vec![0.0; nnz]);
    for &k in &by_row {
        let at = &mut next[cols[k]];
        rowval[*at] = rows[k];
        nzval[*at] = vals[k];
        *at += 1;
    }
    let (mut write, mut read) = (0, 0);
    for j in 0..n {
        let (first, end) = (write, colptr[j + 1]);
        while read < end {
            if write > first && rowval[write - 1] == rowval[read] {
                nzval[write - 1] += nzval[read];
            } else {
                rowval[write] = rowval[read];
                nzval[write] = nzval[read];
                write += 1;
            }
            read += 1;
        }
        colptr[j + 1] = write;
    }
    rowval.truncate(write);
    nzval.truncate(write);
    CscMatrix::new(m, n, colptr, rowval, nzval)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against Clarabel's own constructor, on triplets in random order with repeated
    /// entries (summed in the same order: equal bit for bit), empty rows and columns.
    #[test]
    fn csc_from_triplets_builds_clarabels_matrix() {
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = |bound: usize| -> usize {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % bound as u64) as usize
        };
        for (m, n, nnz) in [
            (1usize, 1usize, 0usize),
            (1, 1, 3),
            (7, 5, 40),
            (50, 80, 600),
            (300, 40, 2000),
        ] {
            let (mut rows, mut cols, mut vals) = (vec![], vec![], vec![]);
            for _ in 0..nnz {
                // Rows and columns past m/2 and n/2 are left empty now and then.
                let (halve_rows, halve_cols) = (1 + next(2), 1 + next(2));
                rows.push(next(m.div_ceil(halve_rows)));
                cols.push(next(n.div_ceil(halve_cols)));
                vals.push(next(2001) as f64 / 7.0 - 140.0);
            }
            let ours = csc_from_triplets(m, n, &rows, &cols, &vals);
            let theirs = CscMatrix::new_from_triplets(m, n, rows, cols, vals);
            assert_eq!((ours.m, ours.n), (theirs.m, theirs.n));
            assert_eq!(ours.colptr, theirs.colptr, "{m}x{n}, {nnz}");
            assert_eq!(ours.rowval, theirs.rowval, "{m}x{n}, {nnz}");
            let same = ours
                .nzval
                .iter()
                .zip(&theirs.nzval)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(
                same && ours.nzval.len() == theirs.nzval.len(),
                "{m}x{n}, {nnz}"
            );
        }
    }
}
