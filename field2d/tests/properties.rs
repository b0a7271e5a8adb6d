//! Laws of the pixel convention and the sampler over arbitrary image sizes and seeds.

use field2d::{pixel_at, pixel_center, PixelSampler, Target};
use proptest::prelude::*;

proptest! {
    #[test]
    fn pixel_at_inverts_pixel_center(w in 1u32..5000, h in 1u32..5000, fu in 0.0f64..1.0, fv in 0.0f64..1.0) {
        let (u, v) = ((fu * w as f64) as u32, (fv * h as f64) as u32);
        let [x, y] = pixel_center(u, v, w, h);
        prop_assert!(x > 0.0 && x < 1.0 && y > 0.0 && y < 1.0);
        prop_assert_eq!(pixel_at(x, y, w, h).unwrap(), (u, v));
    }

    #[test]
    fn sampled_pixels_are_in_range_with_their_colours(w in 1u32..40, h in 1u32..40, batch in 1usize..300, seed in any::<u64>()) {
        let data: Vec<f32> = (0..w * h * 3).map(|i| (i % 256) as f32 / 255.0).collect();
        let target = Target::from_data(w, h, data).unwrap();
        let mut s = PixelSampler::new(w, h, batch, seed).unwrap();
        let b = s.sample(&target).unwrap();
        prop_assert_eq!(b.indices.len(), batch);
        for ((&i, xy), rgb) in b.indices.iter().zip(b.coords.chunks(2)).zip(b.colors.chunks(3)) {
            prop_assert!(i < (w * h) as usize);
            let (u, v) = pixel_at(xy[0], xy[1], w, h).unwrap();
            prop_assert_eq!((v * w + u) as usize, i);
            prop_assert_eq!(rgb, &target.data()[3 * i..3 * i + 3]);
        }
    }
}
