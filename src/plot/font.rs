//! The shipped font. plotters is built without its system-font (`ttf`) feature
//! and draws text with ab_glyph from a registered TTF; DejaVu Sans ships in
//! `assets/fonts/` and is compiled into the binary, so no font package is needed.
//! Drawing text before registering panics inside plotters, hence
//! [`ensure_registered`] is called by every drawing entry point.

use std::sync::Once;

static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

/// Register DejaVu Sans under the family names plotters uses (once per process).
pub fn ensure_registered() {
    REGISTER.call_once(|| {
        use plotters::style::{register_font, FontStyle};
        for family in ["sans-serif", "serif", "monospace"] {
            for style in [
                FontStyle::Normal,
                FontStyle::Bold,
                FontStyle::Italic,
                FontStyle::Oblique,
            ] {
                // The bytes are a valid TTF compiled into the binary; a failure
                // here would only leave text undrawn, never panic later.
                let _ = register_font(family, style, FONT);
            }
        }
    });
}
