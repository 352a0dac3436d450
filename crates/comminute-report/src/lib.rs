//! # comminute-report
//!
//! Turns plain data into charts (SVG strings, PNG bytes) and into one self-contained HTML
//! report string. A pure library: it reads and writes no files and prints nothing.
//!
//! Charts are drawn with `plotters`; text uses an embedded DejaVu Sans font, so rendering works
//! on machines without system fonts. Points that cannot be drawn (not finite, or not positive
//! on a log axis) are skipped; a chart with nothing left to draw is [`ReportError::NoData`].
//!
//! ```
//! use comminute_report::{fmt_sig, render_html, render_png, render_svg};
//! use comminute_report::{Block, Chart, HtmlTable, Report, Section, Series};
//!
//! let sizes = [0.075, 0.15, 0.3, 0.6, 1.18, 2.36];
//! let feed: Vec<(f64, f64)> = sizes.iter().map(|&x| (x, (x / 2.36f64).powf(0.8) * 100.0)).collect();
//! let product: Vec<(f64, f64)> = sizes.iter().map(|&x| (x, (x / 0.6f64).powf(0.9).min(1.0) * 100.0)).collect();
//! let chart = Chart::new("Cumulative passing", "Size [mm]", "Passing [%]")
//!     .log_x()
//!     .y_range(0.0, 100.0)
//!     .with_series(Series::line_markers("feed", feed))
//!     .with_series(Series::dashed("product", product));
//!
//! let svg = render_svg(&chart, 800, 500)?;
//! assert!(svg.contains("Cumulative passing"));
//! let png = render_png(&chart, 800, 500)?;
//! assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"));
//!
//! let report = Report {
//!     title: "Ball mill run".into(),
//!     subtitle: "example".into(),
//!     sections: vec![Section {
//!         heading: "Size distributions".into(),
//!         paragraphs: vec!["Feed and product, cumulative passing.".into()],
//!         blocks: vec![
//!             Block::Figure { svg, caption: "Feed and product".into(), png_file: Some("psd.png".into()) },
//!             Block::Table(HtmlTable {
//!                 caption: "P80".into(),
//!                 header: vec!["stream".into(), "P80 [mm]".into()],
//!                 rows: vec![vec!["product".into(), fmt_sig(0.48213, 3)]],
//!             }),
//!         ],
//!     }],
//! };
//! let html = render_html(&report);
//! assert!(html.contains("<td class=\"num\">0.482</td>"));
//! # Ok::<(), comminute_report::ReportError>(())
//! ```

#![warn(missing_docs)]

mod chart;
mod error;
mod html;

pub use chart::{Chart, Series, SeriesStyle, render_png, render_svg};
pub use error::ReportError;
pub use html::{Block, HtmlTable, Report, Section, escape_html, render_html};

/// Formats `x` with `digits` significant digits (at least 1), for table cells.
///
/// Scientific notation (`1.23e-5`, `4.6e7`) is used when the rounded `|x|` is below `1e-3` or
/// at least `1e6`; otherwise fixed notation with trailing zeros kept (`0.500`). Non-finite
/// values give `NaN`, `inf` and `-inf`.
///
/// ```
/// use comminute_report::fmt_sig;
/// assert_eq!(fmt_sig(1.23456, 3), "1.23");
/// assert_eq!(fmt_sig(1234.5, 2), "1200");
/// assert_eq!(fmt_sig(0.000123456, 3), "1.23e-4");
/// assert_eq!(fmt_sig(2.5e7, 2), "2.5e7");
/// assert_eq!(fmt_sig(f64::NAN, 3), "NaN");
/// ```
pub fn fmt_sig(x: f64, digits: usize) -> String {
    if x.is_nan() {
        return "NaN".to_string();
    }
    if x.is_infinite() {
        return if x > 0.0 { "inf" } else { "-inf" }.to_string();
    }
    // More than 17 significant digits carry no information for an f64.
    let digits = digits.clamp(1, 17);
    let x = if x == 0.0 { 0.0 } else { x }; // no "-0"
    let sci = format!("{:.*e}", digits - 1, x);
    // The exponent after rounding to `digits` (so 9.996 -> 1.00e1 counts as 10).
    let exp: i32 = sci.rsplit('e').next().and_then(|e| e.parse().ok()).unwrap_or(0);
    if x != 0.0 && !(-3..6).contains(&exp) {
        sci
    } else {
        // Format the rounded value, so that digits left of the point are rounded too (1200).
        let rounded: f64 = sci.parse().unwrap_or(x);
        let decimals = (digits as i32 - 1 - exp).max(0) as usize;
        format!("{rounded:.decimals$}")
    }
}

/// Significant digits of the numbers in tables ([`fmt_num`]).
pub const TABLE_DIGITS: usize = 4;

/// The one number format of tables, on the terminal and in the HTML reports: [`fmt_sig`] with
/// [`TABLE_DIGITS`] significant digits (an exponent only when `|x|` is below `1e-3` or at least
/// `1e6`), and exactly zero as `0`. Files meant for programs (CSV, JSON) keep full precision.
///
/// ```
/// use comminute_report::fmt_num;
/// assert_eq!(fmt_num(26.636970), "26.64");
/// assert_eq!(fmt_num(1.001579), "1.002");
/// assert_eq!(fmt_num(0.0), "0");
/// assert_eq!(fmt_num(1.234e-5), "1.234e-5");
/// assert_eq!(fmt_num(123456.0), "123500");
/// ```
pub fn fmt_num(x: f64) -> String {
    if x == 0.0 { "0".to_string() } else { fmt_sig(x, TABLE_DIGITS) }
}

#[cfg(test)]
mod tests {
    use super::fmt_sig;

    #[test]
    fn fmt_sig_cases() {
        let cases: &[(f64, usize, &str)] = &[
            (4.56789, 3, "4.57"),
            (-4.56789, 3, "-4.57"),
            (0.5, 3, "0.500"),
            (1234.5, 2, "1200"),
            (1234.5, 6, "1234.50"),
            (9.996, 3, "10.0"),
            (0.001, 3, "0.00100"),
            (0.000999, 3, "9.99e-4"),
            (0.00099999, 2, "0.0010"),
            (999_999.0, 6, "999999"),
            (999_999.7, 3, "1.00e6"),
            (1e6, 3, "1.00e6"),
            (-2.5e-7, 2, "-2.5e-7"),
            (0.0, 3, "0.00"),
            (-0.0, 3, "0.00"),
            (42.0, 0, "40"),
            (1.0 / 3.0, 40, "0.33333333333333331"),
            (f64::NAN, 3, "NaN"),
            (f64::INFINITY, 3, "inf"),
            (f64::NEG_INFINITY, 3, "-inf"),
            (f64::MAX, 3, "1.80e308"),
            (5e-324, 2, "4.9e-324"),
        ];
        for &(x, d, want) in cases {
            assert_eq!(fmt_sig(x, d), want, "fmt_sig({x:e}, {d})");
        }
    }
}
