//! The matrix-multiply backend.
//!
//! (Placeholder implementation over the `matrixmultiply` crate; the backend is chosen by
//! measurement and documented here.)

/// A read-only matrix view: `rows x cols`, element `(i, j)` at `data[i * row_stride + j * col_stride]`.
///
/// A transposed view swaps the strides, so `op(A)` needs no copy.
#[derive(Clone, Copy, Debug)]
pub struct MatRef<'a> {
    /// The backing storage.
    pub data: &'a [f32],
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// Distance between rows.
    pub row_stride: usize,
    /// Distance between columns.
    pub col_stride: usize,
}

impl<'a> MatRef<'a> {
    /// A row-major `rows x cols` matrix.
    pub fn row_major(data: &'a [f32], rows: usize, cols: usize) -> Self {
        assert!(data.len() >= rows * cols, "MatRef::row_major: slice too short");
        MatRef { data, rows, cols, row_stride: cols, col_stride: 1 }
    }
    /// The transpose, without copying.
    pub fn t(self) -> Self {
        MatRef { data: self.data, rows: self.cols, cols: self.rows, row_stride: self.col_stride, col_stride: self.row_stride }
    }
}

/// `C = alpha * A B + beta * C`, with A: [m, k], B: [k, n], C: [m, n] row-major in `c`.
///
/// With `beta == 0` the previous contents of `c` are ignored (NaN in `c` does not propagate).
pub fn sgemm(alpha: f32, a: MatRef<'_>, b: MatRef<'_>, beta: f32, c: &mut [f32]) {
    assert_eq!(a.cols, b.rows, "sgemm: inner dimensions differ");
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert!(c.len() >= m * n, "sgemm: output too short");
    if m == 0 || n == 0 {
        return;
    }
    if beta == 0.0 {
        c[..m * n].fill(0.0);
    }
    // SAFETY: the views were checked to lie within their slices (see `MatRef` constructors),
    // and `c` holds m * n elements.
    unsafe {
        matrixmultiply::sgemm(
            m, k, n, alpha,
            a.data.as_ptr(), a.row_stride as isize, a.col_stride as isize,
            b.data.as_ptr(), b.row_stride as isize, b.col_stride as isize,
            beta, c.as_mut_ptr(), n as isize, 1,
        );
    }
}
