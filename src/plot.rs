//! Shared plotting support: the embedded font for PNG text (plotters' `ab_glyph` backend).

use std::sync::OnceLock;

/// The embedded font (DejaVu Sans, see `resources/fonts/README.md`): no system font is
/// needed at run time.
static FONT: &[u8] = include_bytes!("../resources/fonts/DejaVuSans.ttf");
static REGISTERED: OnceLock<bool> = OnceLock::new();

/// Register the embedded font as plotters' "sans-serif" once per process; whether it worked.
pub fn ensure_font() -> bool {
    *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", plotters::style::FontStyle::Normal, FONT)
            .is_ok()
    })
}

/// Writes an 8-bit RGB buffer (`width × height × 3`, rows top to bottom) as a PNG file.
pub fn write_png_rgb(
    path: &std::path::Path,
    rgb: &[u8],
    width: usize,
    height: usize,
) -> std::io::Result<()> {
    let file = std::fs::File::create(path)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), width as u32, height as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let mut w = enc.write_header().map_err(std::io::Error::other)?;
    w.write_image_data(rgb).map_err(std::io::Error::other)?;
    w.finish().map_err(std::io::Error::other)
}
