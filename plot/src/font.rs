//! The figures' font: DejaVu Sans embedded in the binary (the `dejavu` crate), registered
//! once with plotters' `ab_glyph` text renderer. No system font is looked up, so a figure
//! looks the same on every machine, and on one without fonts.

use std::sync::Once;

use plotters::style::{register_font, FontStyle};

/// The family name the figures use.
pub const FAMILY: &str = "sans-serif";

pub fn register() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The embedded files are valid fonts; failing here would be a build defect.
        let fonts = [
            (FontStyle::Normal, dejavu::sans::regular()),
            (FontStyle::Bold, dejavu::sans::bold()),
        ];
        for (style, bytes) in fonts {
            if register_font(FAMILY, style, bytes).is_err() {
                panic!("the embedded DejaVu font does not load");
            }
        }
    });
}
