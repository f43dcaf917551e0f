//! Images as the policies see them: `image[channel][row][col]`, row 0 at the
//! top, column 0 at the left, channels [depth, R, G, B], stored flat.

/// Channels of a frame: depth (metres, 0 for a miss or beyond range), then
/// red, green and blue in [0, 1].
pub const CHANNELS: usize = 4;
/// Index of the depth channel.
pub const DEPTH: usize = 0;

/// A `CHANNELS` × height × width image of any scalar type, flat in
/// channel-major, row-major order.
#[derive(Clone, Debug, PartialEq)]
pub struct Image<T> {
    /// Rows.
    pub height: usize,
    /// Columns.
    pub width: usize,
    /// `data[(c·height + i)·width + j]` is channel c of pixel (i, j).
    pub data: Vec<T>,
}

impl<T: Copy> Image<T> {
    /// An image filled with `fill`.
    pub fn filled(height: usize, width: usize, fill: T) -> Image<T> {
        Image {
            height,
            width,
            data: vec![fill; CHANNELS * height * width],
        }
    }

    /// The flat index of channel `c` of pixel (`i`, `j`).
    #[inline]
    pub fn index(&self, c: usize, i: usize, j: usize) -> usize {
        (c * self.height + i) * self.width + j
    }

    /// Channel `c` of pixel (`i`, `j`).
    #[inline]
    pub fn get(&self, c: usize, i: usize, j: usize) -> T {
        self.data[self.index(c, i, j)]
    }

    /// Sets channel `c` of pixel (`i`, `j`).
    #[inline]
    pub fn set(&mut self, c: usize, i: usize, j: usize, v: T) {
        let k = self.index(c, i, j);
        self.data[k] = v;
    }

    /// One channel as a row-major height × width slice.
    pub fn channel(&self, c: usize) -> &[T] {
        let n = self.height * self.width;
        &self.data[c * n..(c + 1) * n]
    }

    /// The image with every entry passed through `f`.
    pub fn map<S>(&self, f: impl Fn(T) -> S) -> Image<S> {
        Image {
            height: self.height,
            width: self.width,
            data: self.data.iter().map(|&x| f(x)).collect(),
        }
    }
}
