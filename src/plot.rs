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
