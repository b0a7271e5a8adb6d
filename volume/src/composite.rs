//! Compositing a batch of rays: colour, expected depth and opacity.

use rayon::iter::Either;
use rayon::prelude::*;

use crate::kernel::{forward_ray, RayIn, Scratch};
use crate::validate::{check_len, check_values, finite, rays_of, FINITE};
use crate::Error;

/// Rays are processed in blocks of this many per parallel task. Each ray's result depends only
/// on that ray, so the output is the same for any thread count.
pub(crate) const BLOCK: usize = 64;

/// A checked batch of rays as the per-ray kernels see it: the dense [`CompositeInput`] and the
/// packed [`PackedInput`](crate::PackedInput), which differ only in where each ray's samples
/// lie.
pub(crate) trait RayBatch<'a>: Sync {
    /// The sample range `a..b` of ray `r` (shapes already checked); the rays' samples lie
    /// back to back.
    fn span(&self, r: usize) -> (usize, usize);
    /// The slices of ray `r` (shapes already checked).
    fn ray(&self, r: usize) -> RayIn<'a>;
    /// Whether the input has sample distances `t` (so that depth can be rendered).
    fn has_t(&self) -> bool;
    /// Scans every per-sample value; the first one out of its domain (flat sample index) is
    /// the error.
    fn check_sample_values(&self) -> Result<(), Error>;
    /// Checks the lengths of the per-sample arrays for `n` samples in all (`shapes`: the
    /// expected shapes of a one-value and of a colour array, for the errors), the background
    /// of `rays` rays and `early_stop`.
    fn check_shapes(&self, rays: usize, n: usize, shapes: [&'static str; 2]) -> Result<(), Error>;
}

/// For an input type with the fields `sigmas`, `rgbs`, `deltas`, `t`, `background`,
/// `ray_backgrounds` and `early_stop` (laid out as in [`CompositeInput`]) and one more field
/// that says where each ray's samples lie (`layout`): `new`, the builder methods `with_*` and
/// [`RayBatch`], given the type's `span` (the one method that depends on the layout).
macro_rules! batch_input {
    ($input:ident, $layout:ident: $layout_ty:ty, $($span:tt)+) => {
        impl<'a> $input<'a> {
            /// Input without depth, background or early termination.
            pub fn new(
                $layout: $layout_ty,
                sigmas: &'a [f32],
                rgbs: &'a [f32],
                deltas: &'a [f32],
            ) -> Self {
                $input {
                    $layout,
                    sigmas,
                    rgbs,
                    deltas,
                    t: None,
                    background: [0.0; 3],
                    ray_backgrounds: None,
                    early_stop: 0.0,
                }
            }

            /// The same input with sample distances, so that depth is rendered.
            pub fn with_t(mut self, t: &'a [f32]) -> Self {
                self.t = Some(t);
                self
            }

            /// The same input with one background colour for every ray.
            pub fn with_background(mut self, colour: [f32; 3]) -> Self {
                self.background = colour;
                self
            }

            /// The same input with a background colour per ray, `[rays, 3]`.
            pub fn with_ray_backgrounds(mut self, colours: &'a [f32]) -> Self {
                self.ray_backgrounds = Some(colours);
                self
            }

            /// The same input with early termination below transmittance `eps`.
            pub fn with_early_stop(mut self, eps: f32) -> Self {
                self.early_stop = eps;
                self
            }
        }

        impl<'a> $crate::composite::RayBatch<'a> for $input<'a> {
            $($span)+

            #[inline]
            fn ray(&self, r: usize) -> $crate::kernel::RayIn<'a> {
                let (a, b) = self.span(r);
                $crate::kernel::RayIn {
                    sigmas: &self.sigmas[a..b],
                    deltas: &self.deltas[a..b],
                    rgbs: &self.rgbs[3 * a..3 * b],
                    t: match self.t {
                        Some(t) => &t[a..b],
                        None => &[],
                    },
                    background: $crate::composite::ray_background(
                        self.background,
                        self.ray_backgrounds,
                        r,
                    ),
                    stop: self.early_stop,
                }
            }

            fn has_t(&self) -> bool {
                self.t.is_some()
            }

            fn check_shapes(
                &self,
                rays: usize,
                n: usize,
                shapes: [&'static str; 2],
            ) -> Result<(), $crate::Error> {
                use $crate::validate::check_len;
                let [shape, rgb_shape] = shapes;
                check_len("sigmas", self.sigmas.len(), n, shape)?;
                check_len("rgbs", self.rgbs.len(), 3 * n, rgb_shape)?;
                check_len("deltas", self.deltas.len(), n, shape)?;
                if let Some(t) = self.t {
                    check_len("t", t.len(), n, shape)?;
                }
                $crate::composite::check_background_and_early_stop(
                    &self.background,
                    self.ray_backgrounds,
                    self.early_stop,
                    rays,
                )
            }

            fn check_sample_values(&self) -> Result<(), $crate::Error> {
                use $crate::validate::{check_values, finite, non_neg, FINITE, NON_NEG};
                check_values("sigmas", self.sigmas, non_neg, NON_NEG)?;
                check_values("deltas", self.deltas, non_neg, NON_NEG)?;
                check_values("rgbs", self.rgbs, finite, FINITE)?;
                if let Some(t) = self.t {
                    check_values("t", t, finite, FINITE)?;
                }
                Ok(())
            }
        }
    };
}
pub(crate) use batch_input;

/// The samples of a batch of rays with the same number of samples each, and how to composite
/// them.
///
/// Shapes: `sigmas` `[rays, samples]`, `rgbs` `[rays, samples, 3]`, `deltas` `[rays, samples]`,
/// `t` `[rays, samples]`. The number of rays is `sigmas.len() / samples`.
///
/// Domain: `sigmas` and `deltas` finite and `>= 0` (densities come out of a ReLU, softplus or
/// exp; a negative density would let transmittance exceed 1), `rgbs`, `t` and the background
/// finite (not restricted to `[0, 1]`). Anything else is an [`Error::Value`].
#[derive(Clone, Copy, Debug)]
pub struct CompositeInput<'a> {
    /// Samples per ray (> 0).
    pub samples: usize,
    /// Densities `sigma_i >= 0`, `[rays, samples]`.
    pub sigmas: &'a [f32],
    /// Colours `c_i`, `[rays, samples, 3]`.
    pub rgbs: &'a [f32],
    /// Interval lengths `delta_i >= 0`, `[rays, samples]`.
    pub deltas: &'a [f32],
    /// Sample distances `t_i` along the ray (typically interval midpoints), `[rays, samples]`;
    /// needed for the expected depth only.
    pub t: Option<&'a [f32]>,
    /// The colour that shows through where a ray is not fully absorbed (`C += T_N b`), RGB;
    /// black (`[0, 0, 0]`, the default) adds nothing.
    pub background: [f32; 3],
    /// One background colour per ray, `[rays, 3]`, in place of `background` (random
    /// backgrounds during training, for example).
    pub ray_backgrounds: Option<&'a [f32]>,
    /// Early ray termination: when `> 0`, each ray stops at the first sample whose exclusive
    /// transmittance `T_i` is below this; that and the later samples get weight 0 and gradient
    /// 0, and the remaining `T_i` goes to the background. `0` (the default) renders every
    /// sample. Must lie in `[0, 1]`.
    pub early_stop: f32,
}

batch_input! {
    CompositeInput,
    samples: usize,
    #[inline]
    fn span(&self, r: usize) -> (usize, usize) {
        (r * self.samples, (r + 1) * self.samples)
    }
}

impl CompositeInput<'_> {
    /// Checks every shape, the background and `early_stop`; returns the number of rays.
    /// Does not scan the per-sample values (the kernels do that on the fly).
    pub fn rays(&self) -> Result<usize, Error> {
        let s = self.samples;
        let rays = rays_of("sigmas", self.sigmas.len(), s)?;
        self.check_shapes(rays, rays * s, ["[rays, samples]", "[rays, samples, 3]"])?;
        Ok(rays)
    }
}

/// The background colour of ray `r`: its own when there is one per ray (shapes already
/// checked), else the one of every ray.
#[inline]
pub(crate) fn ray_background(background: [f32; 3], per_ray: Option<&[f32]>, r: usize) -> [f32; 3] {
    match per_ray {
        Some(b) => [b[3 * r], b[3 * r + 1], b[3 * r + 2]],
        None => background,
    }
}

/// Checks the background of `rays` rays (finite; `[rays, 3]` when per ray) and an early-stop
/// threshold (in `[0, 1]`): the checks that dense and packed inputs share.
pub(crate) fn check_background_and_early_stop(
    background: &[f32; 3],
    per_ray: Option<&[f32]>,
    early_stop: f32,
    rays: usize,
) -> Result<(), Error> {
    check_values("background", background, finite, FINITE)?;
    if let Some(b) = per_ray {
        check_len("background", b.len(), rays * 3, "[rays, 3]")?;
        check_values("background", b, finite, FINITE)?;
    }
    if !(0.0..=1.0).contains(&early_stop) {
        return Err(Error::Value {
            name: "early_stop",
            index: 0,
            value: early_stop,
            requirement: "in [0, 1]",
        });
    }
    Ok(())
}

/// Composited values of a batch of rays.
#[derive(Clone, Debug, PartialEq)]
pub struct Rendered {
    /// Colour `C = sum_i w_i c_i + T_N b`, `[rays, 3]`.
    pub rgb: Vec<f32>,
    /// Expected depth `D = sum_i w_i t_i`, `[rays]`; `None` when the input had no `t`.
    /// Not normalised by opacity (see [`Rendered::normalized_depth`]).
    pub depth: Option<Vec<f32>>,
    /// Opacity `A = sum_i w_i = 1 - T_N`, in `[0, 1]`, `[rays]`.
    pub opacity: Vec<f32>,
}

impl Rendered {
    /// Zeros for `rays` rays, with depth when `with_depth`.
    pub(crate) fn zeros(rays: usize, with_depth: bool) -> Self {
        Rendered {
            rgb: vec![0.0; rays * 3],
            depth: with_depth.then(|| vec![0.0; rays]),
            opacity: vec![0.0; rays],
        }
    }

    /// The depth normalised by opacity, `D / A` (the expected depth of the ray's termination
    /// point given that it terminates), 0 where `A = 0`; `None` without depth. Not
    /// differentiated by [`composite_backward`](crate::composite_backward).
    pub fn normalized_depth(&self) -> Option<Vec<f32>> {
        let depth = self.depth.as_ref()?;
        Some(
            depth
                .iter()
                .zip(&self.opacity)
                .map(|(&d, &a)| if a > 0.0 { d / a } else { 0.0 })
                .collect(),
        )
    }
}

/// Composites a batch of rays (nerfacc's `rendering` / `accumulate_along_rays`).
///
/// With `tau_i = sigma_i delta_i`, optical depth `S_i = sum_{j<i} tau_j`,
/// transmittance `T_i = exp(-S_i)`, `alpha_i = 1 - exp(-tau_i)` and weights
/// `w_i = T_i alpha_i`, per ray:
///
/// - colour `C = sum_i w_i c_i + T_N b` (`b` the background, 0 without one),
/// - expected depth `D = sum_i w_i t_i` (when `t` is given; *not* divided by `A`),
/// - opacity `A = 1 - T_N = sum_i w_i`.
///
/// Returns rgb `[rays, 3]`, depth `[rays]`, opacity `[rays]`. Differentiable with respect to
/// `sigmas` and `rgbs` ([`composite_backward`](crate::composite_backward)); `deltas`, `t` and
/// the background are constants.
///
/// ```
/// use volume::{composite, CompositeInput};
/// // One ray, two samples: a thin red sample in front of an opaque green one.
/// let sigmas = [0.5, 1e3];
/// let rgbs = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
/// let deltas = [1.0, 1.0];
/// let out = composite(&CompositeInput::new(2, &sigmas, &rgbs, &deltas)).unwrap();
/// let a0 = 1.0 - (-0.5f32).exp(); // 0.393
/// assert!((out.rgb[0] - a0).abs() < 1e-6);
/// assert!((out.rgb[1] - (1.0 - a0)).abs() < 1e-6);
/// assert!((out.opacity[0] - 1.0).abs() < 1e-6);
/// ```
pub fn composite(input: &CompositeInput) -> Result<Rendered, Error> {
    let rays = input.rays()?;
    let mut out = Rendered::zeros(rays, input.t.is_some());
    let depth = out.depth.as_deref_mut();
    forward_into(input, rays, &mut out.rgb, depth, &mut out.opacity, None)?;
    Ok(out)
}

/// [`composite`] into caller-provided buffers: `rgb` `[rays, 3]`, `depth` `[rays]` (optional; only
/// with `t`), `opacity` `[rays]`. The buffers are overwritten; after an error their contents are
/// unspecified.
pub fn composite_into(
    input: &CompositeInput,
    rgb: &mut [f32],
    depth: Option<&mut [f32]>,
    opacity: &mut [f32],
) -> Result<(), Error> {
    let rays = input.rays()?;
    forward_into(input, rays, rgb, depth, opacity, None)
}

/// The forward of `rays` checked rays into `rgb` `[rays, 3]`, `depth` `[rays]` (optional; only
/// with `t`), `opacity` `[rays]` and `samples_used` `[rays]` (optional): checks the buffers,
/// runs the rays in parallel blocks of [`BLOCK`], then finds the first bad value if a kernel
/// saw one. Shared by the dense and the packed forward.
pub(crate) fn forward_into<'a>(
    input: &impl RayBatch<'a>,
    rays: usize,
    rgb: &mut [f32],
    depth: Option<&mut [f32]>,
    opacity: &mut [f32],
    samples_used: Option<&mut [u32]>,
) -> Result<(), Error> {
    check_len("rgb", rgb.len(), rays * 3, "[rays, 3]")?;
    check_len("opacity", opacity.len(), rays, "[rays]")?;
    if let Some(d) = &depth {
        if !input.has_t() {
            return Err(Error::DepthWithoutT);
        }
        check_len("depth", d.len(), rays, "[rays]")?;
    }
    if let Some(u) = &samples_used {
        check_len("samples_used", u.len(), rays, "[rays]")?;
    }
    let blocks = rays.div_ceil(BLOCK);
    let with_depth = depth.is_some();
    let ok = rgb
        .par_chunks_mut(3 * BLOCK)
        .zip(opacity.par_chunks_mut(BLOCK))
        .zip(blocks_of(depth, blocks))
        .zip(blocks_of(samples_used, blocks))
        .enumerate()
        .map(|(b, (((rgb, opacity), depth), used))| {
            let r0 = b * BLOCK;
            if with_depth {
                forward_block::<true>(input, r0, rgb, opacity, depth, used)
            } else {
                forward_block::<false>(input, r0, rgb, opacity, depth, used)
            }
        })
        .reduce(|| true, |a, b| a & b);
    if !ok {
        input.check_sample_values()?;
    }
    Ok(())
}

/// `out` in blocks of [`BLOCK`], or `blocks` empty blocks without it (so that one zip serves
/// every combination of optional outputs).
fn blocks_of<T: Send>(
    out: Option<&mut [T]>,
    blocks: usize,
) -> impl IndexedParallelIterator<Item = &mut [T]> {
    match out {
        Some(out) => Either::Left(out.par_chunks_mut(BLOCK)),
        None => Either::Right((0..blocks).into_par_iter().map(|_| <&mut [T]>::default())),
    }
}

/// Composites the rays `r0..r0 + opacity.len()` (with depth when `DEPTH`; `depth` and `used`
/// are empty when not wanted); `false` when a kernel saw a value out of its domain.
fn forward_block<'a, const DEPTH: bool>(
    input: &impl RayBatch<'a>,
    r0: usize,
    rgb: &mut [f32],
    opacity: &mut [f32],
    depth: &mut [f32],
    used: &mut [u32],
) -> bool {
    let mut ok = true;
    let mut ch = Scratch::new();
    for j in 0..opacity.len() {
        let o = forward_ray::<DEPTH>(&input.ray(r0 + j), &mut ch);
        rgb[3 * j..3 * j + 3].copy_from_slice(&o.rgb);
        opacity[j] = o.opacity;
        if DEPTH {
            depth[j] = o.depth;
        }
        if let Some(u) = used.get_mut(j) {
            *u = o.used as u32;
        }
        ok &= o.ok;
    }
    ok
}
