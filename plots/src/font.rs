//! The one font every chart writes with: found once per process, from `VANTAGE_FONT` or the
//! usual system places (plotters' ab_glyph backend reads no system font by itself).

use std::path::PathBuf;
use std::sync::OnceLock;

use plotters::style::{register_font, FontStyle};

use crate::PlotError;

/// A .ttf (or .otf) file to draw text with, ahead of the system's.
pub const FONT_ENV: &str = "VANTAGE_FONT";

/// Where Linux distributions put a sans-serif TrueType font (Debian's fonts-dejavu-core
/// first), then macOS.
const SYSTEM_FONTS: [&str; 8] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu-sans-fonts/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/usr/share/fonts/liberation-sans/LiberationSans-Regular.ttf",
    "/usr/share/fonts/truetype/freefont/FreeSans.ttf",
    "/Library/Fonts/Arial.ttf",
];

fn candidates() -> Vec<PathBuf> {
    std::env::var_os(FONT_ENV)
        .map(PathBuf::from)
        .into_iter()
        .chain(SYSTEM_FONTS.iter().map(PathBuf::from))
        .collect()
}

fn load() -> Result<(), PlotError> {
    let tried = candidates();
    let Some((path, bytes)) = tried
        .iter()
        .find_map(|p| std::fs::read(p).ok().map(|b| (p.clone(), b)))
    else {
        return Err(PlotError::NoFont {
            tried: tried
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", "),
        });
    };
    // Registered fonts live as long as the process: leaking the one file is what plotters asks.
    let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
    for style in [FontStyle::Normal, FontStyle::Bold] {
        register_font("sans-serif", style, bytes)
            .map_err(|_| PlotError::BadFont { path: path.clone() })?;
    }
    Ok(())
}

/// Registers the font on first use; every later call gives the same answer.
pub fn ensure_font() -> Result<(), PlotError> {
    static LOADED: OnceLock<Result<(), PlotError>> = OnceLock::new();
    LOADED.get_or_init(load).clone()
}
