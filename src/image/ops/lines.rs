//! Separable processing: apply a 1-D operation to every grid line along one axis, in
//! parallel and deterministically (each line is processed by exactly one task from its own
//! input values, so the result does not depend on the thread count).

use rayon::prelude::*;

/// Apply `f(scratch, line)` in place to every line of `data` (x-fastest, `dims`) along
/// `axis` (0, 1 or 2). `init` makes one scratch value per rayon task; `f` must overwrite
/// whatever it reads from the scratch, so that results never depend on task scheduling.
pub(crate) fn for_each_line<T, S, I, F>(
    data: &mut [T],
    dims: [usize; 3],
    axis: usize,
    init: I,
    f: F,
) where
    T: Copy + Send + Sync + Default,
    S: Send,
    I: Fn() -> S + Sync + Send,
    F: Fn(&mut S, &mut [T]) + Sync + Send,
{
    let [nx, ny, nz] = dims;
    debug_assert_eq!(data.len(), nx * ny * nz);
    match axis {
        0 => data
            .par_chunks_mut(nx)
            .for_each_init(&init, |s, line| f(s, line)),
        1 => data.par_chunks_mut(nx * ny).for_each_init(
            || (init(), vec![T::default(); ny]),
            |(s, buf), slice| {
                for i in 0..nx {
                    for (j, b) in buf.iter_mut().enumerate() {
                        *b = slice[i + nx * j];
                    }
                    f(s, buf);
                    for (j, b) in buf.iter().enumerate() {
                        slice[i + nx * j] = *b;
                    }
                }
            },
        ),
        _ => {
            let src: &[T] = data;
            // Phase 1: for each j, the processed (i, j, ·) columns of plane j, stored [k][i].
            let planes: Vec<Vec<T>> = (0..ny)
                .into_par_iter()
                .map_init(
                    || (init(), vec![T::default(); nz]),
                    |(s, buf), j| {
                        let mut out = vec![T::default(); nx * nz];
                        for i in 0..nx {
                            for (k, b) in buf.iter_mut().enumerate() {
                                *b = src[i + nx * (j + ny * k)];
                            }
                            f(s, buf);
                            for (k, b) in buf.iter().enumerate() {
                                out[k * nx + i] = *b;
                            }
                        }
                        out
                    },
                )
                .collect();
            // Phase 2: scatter back, one z-slice per task.
            data.par_chunks_mut(nx * ny)
                .enumerate()
                .for_each(|(k, slice)| {
                    for (j, plane) in planes.iter().enumerate() {
                        slice[j * nx..(j + 1) * nx].copy_from_slice(&plane[k * nx..(k + 1) * nx]);
                    }
                });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Prefix sums along each axis must match a direct triple loop.
    #[test]
    fn lines_along_every_axis() {
        let dims = [3, 4, 5];
        let n = 60;
        for axis in 0..3 {
            let mut d: Vec<u32> = (0..n as u32).collect();
            for_each_line(
                &mut d,
                dims,
                axis,
                || (),
                |_, line| {
                    for t in 1..line.len() {
                        line[t] += line[t - 1];
                    }
                },
            );
            for k in 0..5 {
                for j in 0..4 {
                    for i in 0..3 {
                        let c = [i, j, k];
                        let mut expect = 0;
                        for t in 0..=c[axis] {
                            let mut q = c;
                            q[axis] = t;
                            expect += (q[0] + 3 * (q[1] + 4 * q[2])) as u32;
                        }
                        assert_eq!(d[i + 3 * (j + 4 * k)], expect, "axis {axis} at {c:?}");
                    }
                }
            }
        }
    }
}
