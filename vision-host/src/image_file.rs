//! Reading a photograph or a render from a file, whatever the camera or
//! phone wrote: PNG, JPEG, BMP, WebP or TIFF, in grey, RGB or RGBA, 8 or
//! 16 bits a channel. Everything the vision runs on is 8-bit RGB, so each
//! is converted once here (alpha dropped, 16 bits scaled to 8).

use std::path::{Path, PathBuf};

use image::RgbImage;

/// File extensions read (lower case), as the `image` crate's decoders
/// built into this workspace.
pub const EXTENSIONS: [&str; 7] = ["png", "jpg", "jpeg", "bmp", "webp", "tif", "tiff"];

/// An image file that could not be read.
#[derive(Debug, thiserror::Error)]
#[error("cannot read image {}: {reason}", path.display())]
pub struct ImageFileError {
    /// The file.
    pub path: PathBuf,
    /// Why: missing, unreadable, not an image, an unsupported format.
    pub reason: String,
}

/// True when `path`'s extension is one of [`EXTENSIONS`] (any case).
pub fn has_image_extension(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
        .is_some_and(|e| EXTENSIONS.contains(&e.as_str()))
}

/// Reads `path` as 8-bit RGB. The format is taken from the file's bytes,
/// not its name, so a JPEG saved as `.png` still reads.
pub fn read_rgb(path: &Path) -> Result<RgbImage, ImageFileError> {
    let fail = |reason: String| ImageFileError {
        path: path.to_path_buf(),
        reason,
    };
    let reader = image::ImageReader::open(path)
        .map_err(|e| fail(e.to_string()))?
        .with_guessed_format()
        .map_err(|e| fail(e.to_string()))?;
    if reader.format().is_none() {
        return Err(fail(format!(
            "not an image in a format read here ({})",
            EXTENSIONS.join(", ")
        )));
    }
    reader
        .decode()
        .map(|i| i.to_rgb8())
        .map_err(|e| fail(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{DynamicImage, ImageFormat, Luma, Rgb, Rgba};

    fn dir(test: &str) -> PathBuf {
        let d =
            std::env::temp_dir().join(format!("robochop-image-file-{test}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).expect("temp dir");
        d
    }

    /// A 16x8 picture: left half red, right half blue.
    fn picture() -> RgbImage {
        RgbImage::from_fn(16, 8, |x, _| {
            if x < 8 {
                Rgb([200, 30, 30])
            } else {
                Rgb([30, 30, 200])
            }
        })
    }

    #[test]
    fn every_format_reads_back_as_the_same_picture() {
        let d = dir("formats");
        let rgb = DynamicImage::ImageRgb8(picture());
        for (ext, format, tolerance) in [
            ("png", ImageFormat::Png, 0),
            ("jpg", ImageFormat::Jpeg, 40),
            ("bmp", ImageFormat::Bmp, 0),
            ("webp", ImageFormat::WebP, 0),
            ("tiff", ImageFormat::Tiff, 0),
        ] {
            let path = d.join(format!("p.{ext}"));
            rgb.save_with_format(&path, format).expect("write");
            assert!(has_image_extension(&path));
            let back = read_rgb(&path).unwrap_or_else(|e| panic!("{ext}: {e}"));
            assert_eq!(back.dimensions(), (16, 8), "{ext}");
            for (x, y) in [(2, 4), (13, 4)] {
                let (a, b) = (back.get_pixel(x, y).0, picture().get_pixel(x, y).0);
                let worst = a
                    .iter()
                    .zip(b)
                    .map(|(p, q)| p.abs_diff(q))
                    .max()
                    .unwrap_or(0);
                assert!(
                    worst <= tolerance,
                    "{ext} at ({x}, {y}): {a:?} against {b:?}"
                );
            }
        }
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn grey_rgba_and_16_bit_become_8_bit_rgb() {
        let d = dir("depths");
        let centre = |name: &str| read_rgb(&d.join(name)).expect(name).get_pixel(1, 1).0;
        let grey = image::GrayImage::from_pixel(4, 4, Luma([90]));
        grey.save(d.join("grey.png")).expect("write");
        assert_eq!(centre("grey.png"), [90, 90, 90]);
        let rgba = image::RgbaImage::from_pixel(4, 4, Rgba([10, 20, 30, 0]));
        rgba.save(d.join("rgba.png")).expect("write");
        assert_eq!(centre("rgba.png"), [10, 20, 30]);
        let deep =
            image::ImageBuffer::<Rgb<u16>, Vec<u16>>::from_pixel(4, 4, Rgb([65535, 0, 32896]));
        deep.save(d.join("deep.png")).expect("write");
        assert_eq!(centre("deep.png"), [255, 0, 128]);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn the_format_comes_from_the_bytes_and_junk_names_the_file() {
        let d = dir("junk");
        let jpeg_named_png = d.join("photo.png");
        DynamicImage::ImageRgb8(picture())
            .save_with_format(&jpeg_named_png, ImageFormat::Jpeg)
            .expect("write");
        assert!(read_rgb(&jpeg_named_png).is_ok());
        let junk = d.join("notes.jpg");
        std::fs::write(&junk, b"not a picture").expect("write");
        let e = read_rgb(&junk).expect_err("junk");
        assert!(e.to_string().contains("notes.jpg"), "{e}");
        let e = read_rgb(&d.join("missing.png")).expect_err("missing");
        assert!(e.to_string().contains("missing.png"), "{e}");
        assert!(!has_image_extension(Path::new("a.txt")));
        assert!(has_image_extension(Path::new("A.JPEG")));
        let _ = std::fs::remove_dir_all(&d);
    }
}
