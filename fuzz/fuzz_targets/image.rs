//! Bytes as an image file, through both users of the one decoder (`formats::decode_image_bytes`):
//! a dataset frame (`scene::decode_image_bytes`, which the Blender and instant-ngp loaders use,
//! then the conversion note) and the image of `nerf fit-image` (`field2d::Target::decode`).
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(d) = scene::decode_image_bytes(data, Path::new("frame.png")) {
        let _ = d.conversion(scene::Background::White);
        assert!(d.rgba.iter().all(|v| (0.0..=1.0).contains(v)));
    }
    // fit-image's decode (Target::decode: the size checked from the header first).
    let _ = field2d::Target::decode(data);
});
