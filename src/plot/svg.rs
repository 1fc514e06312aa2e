//! A placed figure as SVG text. Groups carry classes (`panel`, `legend`, `marks`) and
//! `data-*` attributes so that tests and stylesheets find the parts.

use std::fmt::Write;

use super::figure::{Figure, Line, Marker, Style};
use super::font::FAMILY;
use super::layout::{
    Layout, Legend, PanelLayout, Swatch, LABEL_SIZE, LEGEND_LINE, LEGEND_SIZE, MARK_SIZE, SWATCH,
    TICK_SIZE, TITLE_SIZE,
};

const FRAME: &str = "#333333";
const GRID: &str = "#e4e4e4";
const MARK: &str = "#7a7a7a";
const TEXT: &str = "#222222";

/// `figure` placed by `layout`, as an SVG document.
pub fn render(figure: &Figure, layout: &Layout) -> String {
    let mut out = String::with_capacity(64 * 1024);
    let (w, h) = (layout.width, layout.height);
    // `write!` into a String cannot fail.
    let _ = write!(
        out,
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" \
         font-family=\"{FAMILY}, Verdana, sans-serif\" fill=\"{TEXT}\">\n<title>{}</title>\n\
         <rect width=\"{w}\" height=\"{h}\" fill=\"#ffffff\"/>\n",
        escape(&figure.title)
    );
    let (title, baseline) = &layout.title;
    for (i, line) in title.iter().enumerate() {
        let _ = writeln!(
            out,
            "<text class=\"title\" x=\"16\" y=\"{:.1}\" font-size=\"{TITLE_SIZE}\" font-weight=\"bold\">{}</text>",
            baseline + i as f64 * 22.0,
            escape(line)
        );
    }
    for (i, (panel, place)) in figure.panels.iter().zip(&layout.panels).enumerate() {
        panel_svg(&mut out, figure, i, panel, place);
    }
    if let Some(legend) = &layout.legend {
        legend_svg(&mut out, "figure", legend);
    }
    let (cx, by) = layout.x_label;
    let _ = writeln!(
        out,
        "<text class=\"x-label\" x=\"{cx:.1}\" y=\"{by:.1}\" font-size=\"{LABEL_SIZE}\" text-anchor=\"middle\">{}</text>",
        escape(&figure.x_label)
    );
    out.push_str("</svg>\n");
    out
}

fn panel_svg(
    out: &mut String,
    figure: &Figure,
    i: usize,
    panel: &super::figure::Panel,
    p: &PanelLayout,
) {
    let d = p.data;
    let _ = writeln!(
        out,
        "<g class=\"panel\" data-panel=\"{i}\">\n<clipPath id=\"clip{i}\"><rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\"/></clipPath>",
        d.x, d.y, d.w, d.h
    );
    // Grid first, so everything else is drawn over it.
    for (v, _) in &p.y_ticks {
        let y = p.y.at(*v);
        let _ = writeln!(
            out,
            "<line x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"{GRID}\"/>",
            d.x,
            d.right()
        );
    }
    for (v, _) in &p.x_ticks {
        let x = p.x.at(*v);
        let _ = writeln!(
            out,
            "<line x1=\"{x:.1}\" x2=\"{x:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"{GRID}\"/>",
            d.y,
            d.bottom()
        );
    }
    let _ = writeln!(out, "<g clip-path=\"url(#clip{i})\">");
    for band in &figure.bands {
        let (x0, x1) = (p.x.at(band.x.0), p.x.at(band.x.1));
        let _ = writeln!(
            out,
            "<rect class=\"band\" x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#000000\" fill-opacity=\"0.08\"/>",
            x0.min(x1),
            d.y,
            (x1 - x0).abs(),
            d.h
        );
    }
    for mark in &figure.marks {
        let x = p.x.at(mark.x);
        let _ = writeln!(
            out,
            "<line class=\"mark\" x1=\"{x:.1}\" x2=\"{x:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"{MARK}\" stroke-dasharray=\"2 3\"/>",
            d.y,
            d.bottom()
        );
    }
    for (i, r) in panel.references.iter().enumerate() {
        for v in &r.y {
            let y = p.y.at(*v);
            let _ = writeln!(
                out,
                "<line class=\"reference\" x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"#000000\" stroke-width=\"1.2\" stroke-dasharray=\"{}\"/>",
                d.x,
                d.right(),
                reference_dash(i)
            );
        }
    }
    out.push_str("<g class=\"points\">\n");
    for line in &panel.lines {
        line_svg(out, line, p);
    }
    out.push_str("</g>\n</g>\n");
    let _ = writeln!(
        out,
        "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"none\" stroke=\"{FRAME}\"/>",
        d.x, d.y, d.w, d.h
    );
    for (v, text) in &p.y_ticks {
        let y = p.y.at(*v);
        let _ = writeln!(
            out,
            "<line x1=\"{:.1}\" x2=\"{:.1}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"{FRAME}\"/><text x=\"{:.1}\" y=\"{:.1}\" font-size=\"{TICK_SIZE}\" text-anchor=\"end\">{text}</text>",
            d.x - 4.0,
            d.x,
            d.x - 6.0,
            y + TICK_SIZE * 0.35
        );
    }
    for (v, text) in &p.x_ticks {
        let x = p.x.at(*v);
        let _ = write!(
            out,
            "<line x1=\"{x:.1}\" x2=\"{x:.1}\" y1=\"{:.1}\" y2=\"{:.1}\" stroke=\"{FRAME}\"/>",
            d.bottom(),
            d.bottom() + 4.0
        );
        if p.x_tick_labels {
            let _ = write!(
                out,
                "<text x=\"{x:.1}\" y=\"{:.1}\" font-size=\"{TICK_SIZE}\" text-anchor=\"middle\">{text}</text>",
                d.bottom() + 6.0 + TICK_SIZE
            );
        }
        out.push('\n');
    }
    // The y label, turned, centred on the data's height.
    let cy = d.y + d.h / 2.0;
    let tick_w = p
        .y_ticks
        .iter()
        .map(|(_, t)| super::font::width(t, TICK_SIZE))
        .fold(0.0, f64::max);
    let n = p.y_label.len();
    for (k, line) in p.y_label.iter().enumerate() {
        let lx = d.x - 8.0 - tick_w - 8.0 - (n - 1 - k) as f64 * (LABEL_SIZE + 3.0);
        let _ = writeln!(
            out,
            "<text class=\"y-label\" x=\"{lx:.1}\" y=\"{cy:.1}\" font-size=\"{LABEL_SIZE}\" text-anchor=\"middle\" transform=\"rotate(-90 {lx:.1} {cy:.1})\">{}</text>",
            escape(line)
        );
    }
    if let Some(heading) = &panel.heading {
        let _ = writeln!(
            out,
            "<text class=\"heading\" x=\"{:.1}\" y=\"{:.1}\" font-size=\"{LABEL_SIZE}\" font-weight=\"bold\">{}</text>",
            d.x,
            p.heading_y,
            escape(heading)
        );
    }
    if !p.mark_names.is_empty() {
        out.push_str("<g class=\"marks\">\n");
        for (x, y, name) in &p.mark_names {
            let _ = writeln!(
                out,
                "<text x=\"{x:.1}\" y=\"{y:.1}\" font-size=\"{MARK_SIZE}\" text-anchor=\"middle\" fill=\"#555555\">{}</text>",
                escape(name)
            );
        }
        out.push_str("</g>\n");
    }
    if let Some(legend) = &p.legend {
        legend_svg(out, &i.to_string(), legend);
    }
    out.push_str("</g>\n");
}

fn line_svg(out: &mut String, line: &Line, p: &PanelLayout) {
    let px: Vec<Option<(f64, f64)>> = line
        .points
        .iter()
        .map(|&(x, y)| (x.is_finite() && y.is_finite()).then(|| (p.x.at(x), p.y.at(y))))
        .collect();
    let s = line.style;
    if s.line {
        let mut d = String::with_capacity(px.len() * 14);
        let mut pen_down = false;
        for q in &px {
            match q {
                Some((x, y)) => {
                    let _ = write!(d, "{}{x:.1} {y:.1}", if pen_down { 'L' } else { 'M' });
                    pen_down = true;
                }
                None => pen_down = false,
            }
        }
        let dash = s
            .dash
            .map(|a| format!(" stroke-dasharray=\"{a}\""))
            .unwrap_or_default();
        let _ = writeln!(
            out,
            "<path class=\"line\" d=\"{d}\" fill=\"none\" stroke=\"{}\" stroke-width=\"1.7\" stroke-linejoin=\"round\"{dash}/>",
            s.colour
        );
    }
    if let Some(marker) = s.marker {
        for (x, y) in px.iter().flatten() {
            marker_svg(out, marker, *x, *y, s.colour);
            out.push('\n');
        }
    }
}

/// A marker of about 8 px centred on (x, y), filled white inside its colour so that
/// overlapping points stay visible.
fn marker_svg(out: &mut String, marker: Marker, x: f64, y: f64, colour: &str) {
    let r = 3.6;
    let paint = format!("fill=\"#ffffff\" stroke=\"{colour}\" stroke-width=\"1.5\"");
    let _ = match marker {
        Marker::Circle => write!(out, "<circle cx=\"{x:.1}\" cy=\"{y:.1}\" r=\"{r}\" {paint}/>"),
        Marker::Square => write!(
            out,
            "<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" {paint}/>",
            x - r * 0.9,
            y - r * 0.9,
            1.8 * r,
            1.8 * r
        ),
        Marker::TriangleUp | Marker::TriangleDown => {
            let k = if marker == Marker::TriangleUp { 1.0 } else { -1.0 };
            write!(
                out,
                "<path d=\"M{x:.1} {:.1}L{:.1} {:.1}L{:.1} {:.1}Z\" {paint}/>",
                y - k * 1.2 * r,
                x + 1.1 * r,
                y + k * 0.8 * r,
                x - 1.1 * r,
                y + k * 0.8 * r
            )
        }
        Marker::Diamond => write!(
            out,
            "<path d=\"M{x:.1} {:.1}L{:.1} {y:.1}L{x:.1} {:.1}L{:.1} {y:.1}Z\" {paint}/>",
            y - 1.25 * r,
            x + r,
            y + 1.25 * r,
            x - r
        ),
        Marker::Cross => write!(
            out,
            "<path d=\"M{:.1} {:.1}L{:.1} {:.1}M{:.1} {:.1}L{:.1} {:.1}\" fill=\"none\" stroke=\"{colour}\" stroke-width=\"1.8\"/>",
            x - r,
            y - r,
            x + r,
            y + r,
            x - r,
            y + r,
            x + r,
            y - r
        ),
    };
}

fn legend_svg(out: &mut String, of: &str, legend: &Legend) {
    let r = legend.rect;
    let _ = writeln!(
        out,
        "<g class=\"legend\" data-legend=\"{of}\">\n<rect x=\"{:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{:.1}\" fill=\"#ffffff\" stroke=\"#cccccc\"/>",
        r.x, r.y, r.w, r.h
    );
    for e in &legend.entries {
        let (sx, sy) = (r.x + 8.0, e.y - LEGEND_SIZE * 0.33);
        match &e.swatch {
            Swatch::Line(style) => swatch_line(out, *style, sx, sy),
            Swatch::Reference(i) => {
                let _ = write!(
                    out,
                    "<line x1=\"{sx:.1}\" x2=\"{:.1}\" y1=\"{sy:.1}\" y2=\"{sy:.1}\" stroke=\"#000000\" stroke-width=\"1.2\" stroke-dasharray=\"{}\"/>",
                    sx + SWATCH - 8.0,
                    reference_dash(*i)
                );
            }
            Swatch::Band => {
                let _ = write!(
                    out,
                    "<rect x=\"{sx:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"10\" fill=\"#000000\" fill-opacity=\"0.08\" stroke=\"#bbbbbb\"/>",
                    sy - 5.0,
                    SWATCH - 8.0
                );
            }
        }
        for (k, text) in e.lines.iter().enumerate() {
            let _ = write!(
                out,
                "<text x=\"{:.1}\" y=\"{:.1}\" font-size=\"{LEGEND_SIZE}\">{}</text>",
                r.x + 8.0 + SWATCH,
                e.y + k as f64 * LEGEND_LINE,
                escape(text)
            );
        }
        out.push('\n');
    }
    out.push_str("</g>\n");
}

fn swatch_line(out: &mut String, style: Style, x: f64, y: f64) {
    let end = x + SWATCH - 8.0;
    if style.line {
        let dash = style
            .dash
            .map(|a| format!(" stroke-dasharray=\"{a}\""))
            .unwrap_or_default();
        let _ = write!(
            out,
            "<line x1=\"{x:.1}\" x2=\"{end:.1}\" y1=\"{y:.1}\" y2=\"{y:.1}\" stroke=\"{}\" stroke-width=\"1.7\"{dash}/>",
            style.colour
        );
    }
    if let Some(m) = style.marker {
        marker_svg(out, m, (x + end) / 2.0, y, style.colour);
    }
}

/// The dash pattern of a panel's `i`-th reference line.
fn reference_dash(i: usize) -> &'static str {
    ["7 4", "2 3", "10 3 2 3"][i % 3]
}

/// `text` safe inside an XML element or attribute.
pub fn escape(text: &str) -> String {
    let mut s = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => s.push_str("&amp;"),
            '<' => s.push_str("&lt;"),
            '>' => s.push_str("&gt;"),
            '"' => s.push_str("&quot;"),
            // Control characters are not allowed in XML 1.0.
            c if c.is_control() => s.push(' '),
            c => s.push(c),
        }
    }
    s
}
