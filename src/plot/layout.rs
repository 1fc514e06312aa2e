//! Where everything of a [`Figure`] goes, in pixels: the title, the panels' data areas
//! and axes, the legends beside the data (never over it), the names of the marks above
//! the top panels. Text is measured with the embedded font's advances, so a legend is as
//! wide as its longest entry in the PNG exactly and in a browser's sans-serif nearly.

use super::figure::{Figure, Panel, Style};
use super::font;

/// Figure width [px]; the height follows from the content.
pub const WIDTH: f64 = 960.0;
const PAD: f64 = 16.0;
pub const TITLE_SIZE: f64 = 17.0;
const TITLE_LINE: f64 = 22.0;
pub const LABEL_SIZE: f64 = 13.0;
pub const TICK_SIZE: f64 = 11.0;
pub const LEGEND_SIZE: f64 = 12.0;
pub const LEGEND_LINE: f64 = 15.0;
pub const MARK_SIZE: f64 = 10.0;
const MARK_ROW: f64 = 12.0;
/// The most rows of mark names before a name is left out (its line stays).
const MARK_ROWS: usize = 3;
/// Legend text wraps at this width.
const LEGEND_TEXT_MAX: f64 = 260.0;
/// Swatch and its gap, left of a legend entry's text.
pub const SWATCH: f64 = 30.0;
const LEGEND_PAD: f64 = 8.0;
const LEGEND_GAP: f64 = 14.0;
const ENTRY_GAP: f64 = 5.0;

/// An axis-aligned rectangle [px].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    pub x: f64,
    pub y: f64,
    pub w: f64,
    pub h: f64,
}

impl Rect {
    pub fn right(&self) -> f64 {
        self.x + self.w
    }

    pub fn bottom(&self) -> f64 {
        self.y + self.h
    }

    #[cfg(test)]
    pub fn contains(&self, (x, y): (f64, f64)) -> bool {
        x >= self.x && x <= self.right() && y >= self.y && y <= self.bottom()
    }

    #[cfg(test)]
    pub fn intersects(&self, o: &Rect) -> bool {
        self.x < o.right() && o.x < self.right() && self.y < o.bottom() && o.y < self.bottom()
    }
}

/// A linear map from data to pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scale {
    pub data: (f64, f64),
    pub px: (f64, f64),
}

impl Scale {
    pub fn at(&self, v: f64) -> f64 {
        let (d0, d1) = self.data;
        let (p0, p1) = self.px;
        p0 + (v - d0) / (d1 - d0) * (p1 - p0)
    }
}

/// What a legend entry's swatch shows.
#[derive(Debug, Clone, PartialEq)]
pub enum Swatch {
    Line(Style),
    /// The panel's `n`-th reference (each its own dash pattern).
    Reference(usize),
    Band,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LegendEntry {
    pub swatch: Swatch,
    /// The text, wrapped.
    pub lines: Vec<String>,
    /// Baseline of the first line [px].
    pub y: f64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Legend {
    pub rect: Rect,
    pub entries: Vec<LegendEntry>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PanelLayout {
    pub data: Rect,
    pub x: Scale,
    pub y: Scale,
    pub x_ticks: Vec<(f64, String)>,
    pub y_ticks: Vec<(f64, String)>,
    /// The y label, in one or two lines (outermost first).
    pub y_label: Vec<String>,
    /// Whether this panel writes its x tick labels (the bottom panel of a stack does).
    pub x_tick_labels: bool,
    /// Baseline of the heading, if any.
    pub heading_y: f64,
    /// The mark names written above this panel: x [px], baseline [px], name.
    pub mark_names: Vec<(f64, f64, String)>,
    pub legend: Option<Legend>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    pub width: f64,
    pub height: f64,
    /// The title, wrapped, with the baseline of its first line.
    pub title: (Vec<String>, f64),
    pub panels: Vec<PanelLayout>,
    /// The figure's one legend, when its panels share their lines.
    pub legend: Option<Legend>,
    /// Centre and baseline of the x-axis label.
    pub x_label: (f64, f64),
}

/// Places `figure`.
pub fn layout(figure: &Figure) -> Layout {
    let columns = figure.columns.max(1).min(figure.panels.len().max(1));
    let rows = figure.panels.len().div_ceil(columns).max(1);
    let shared = figure.shared_legend();
    let mut y = PAD;
    let title = wrap(&figure.title, TITLE_SIZE, WIDTH - 2.0 * PAD);
    let title_baseline = y + TITLE_SIZE;
    y += title.len() as f64 * TITLE_LINE + 8.0;

    let x_range = x_range(figure);
    let y_ranges = y_ranges(figure);
    let y_ticks: Vec<Vec<(f64, String)>> = y_ranges.iter().map(|r| ticks(*r)).collect();
    let x_ticks = ticks(x_range);

    // Widths: the y axis of every cell as wide as the widest tick label needs.
    let tick_w = y_ticks
        .iter()
        .flatten()
        .map(|(_, t)| font::width(t, TICK_SIZE))
        .fold(0.0, f64::max);
    let base_h = match (columns, figure.panels.len()) {
        (_, 0 | 1) => 380.0,
        (1, _) => 170.0,
        _ => 210.0,
    };
    // A y label longer than the panel is high takes two lines (the panel is at least
    // `base_h` high).
    let y_labels: Vec<Vec<String>> = figure
        .panels
        .iter()
        .map(|p| wrap(&p.y_label, LABEL_SIZE, base_h - 4.0))
        .collect();
    let label_lines = y_labels.iter().map(Vec::len).max().unwrap_or(1).max(1);
    let axis_w = label_lines as f64 * (LABEL_SIZE + 3.0) + 7.0 + tick_w + 8.0;
    let entries_of = |p: &Panel| legend_items(figure, p);
    let legend_w = |items: &[(Swatch, String)]| {
        if items.is_empty() {
            return 0.0;
        }
        let text = items
            .iter()
            .flat_map(|(_, t)| wrap(t, LEGEND_SIZE, LEGEND_TEXT_MAX))
            .map(|l| font::width(&l, LEGEND_SIZE))
            .fold(0.0, f64::max);
        SWATCH + text + 2.0 * LEGEND_PAD
    };
    let shared_items = if shared {
        entries_of(&figure.panels[0])
    } else {
        Vec::new()
    };
    let shared_w = legend_w(&shared_items);
    let cell_legend_w = if shared {
        0.0
    } else {
        figure
            .panels
            .iter()
            .map(|p| legend_w(&entries_of(p)))
            .fold(0.0, f64::max)
    };
    let grid_w = WIDTH
        - 2.0 * PAD
        - if shared_w > 0.0 {
            shared_w + LEGEND_GAP
        } else {
            0.0
        };
    let cell_w = grid_w / columns as f64;
    let data_w = (cell_w
        - axis_w
        - if cell_legend_w > 0.0 {
            cell_legend_w + LEGEND_GAP
        } else {
            0.0
        }
        - 8.0)
        .max(80.0);

    let headed = figure.panels.iter().any(|p| p.heading.is_some());
    let grid_top = y;
    let mut panels = Vec::with_capacity(figure.panels.len());
    for row in 0..rows {
        let in_row: Vec<usize> =
            (row * columns..((row + 1) * columns).min(figure.panels.len())).collect();
        let heading_y = y + LABEL_SIZE;
        if headed {
            y += LABEL_SIZE + 8.0;
        }
        // The names of the marks above the top row: rows of names that do not overlap.
        let x_scale = |col: usize| {
            let x0 = PAD + col as f64 * cell_w + axis_w;
            Scale {
                data: x_range,
                px: (x0, x0 + data_w),
            }
        };
        let mut names: Vec<Vec<(f64, usize, String)>> = vec![Vec::new(); in_row.len()];
        let mut name_rows = 0;
        if row == 0 {
            for (c, slot) in names.iter_mut().enumerate() {
                *slot = place_names(figure, &x_scale(c));
                name_rows = name_rows.max(slot.iter().map(|(_, r, _)| r + 1).max().unwrap_or(0));
            }
        }
        let names_top = y;
        y += name_rows as f64 * MARK_ROW + if name_rows > 0 { 4.0 } else { 0.0 };
        let legend_heights: Vec<f64> = in_row
            .iter()
            .map(|&i| {
                if shared {
                    0.0
                } else {
                    legend_height(&entries_of(&figure.panels[i]))
                }
            })
            .collect();
        let data_h = legend_heights.iter().copied().fold(base_h, f64::max);
        let last_row = row + 1 == rows;
        for (c, &i) in in_row.iter().enumerate() {
            let x = x_scale(c);
            let data = Rect {
                x: x.px.0,
                y,
                w: data_w,
                h: data_h,
            };
            let yr = y_ranges[i];
            let legend = (!shared)
                .then(|| {
                    let items = entries_of(&figure.panels[i]);
                    (!items.is_empty())
                        .then(|| place_legend(&items, data.right() + LEGEND_GAP, data.y))
                })
                .flatten();
            panels.push(PanelLayout {
                data,
                x,
                y: Scale {
                    data: yr,
                    px: (data.bottom(), data.y),
                },
                x_ticks: x_ticks.clone(),
                y_ticks: y_ticks[i].clone(),
                y_label: y_labels[i].clone(),
                x_tick_labels: columns > 1 || last_row,
                heading_y,
                mark_names: names[c]
                    .iter()
                    .map(|(px, r, n)| {
                        (*px, names_top + MARK_SIZE + *r as f64 * MARK_ROW, n.clone())
                    })
                    .collect(),
                legend,
            });
        }
        y += data_h;
        if columns > 1 || last_row {
            y += TICK_SIZE + 8.0;
        }
        y += if last_row { 0.0 } else { 14.0 };
    }
    let x_label_baseline = y + LABEL_SIZE + 8.0;
    y = x_label_baseline + PAD;
    let x_label_centre = PAD + axis_w + (grid_w - axis_w) / 2.0;
    let legend = (shared && !shared_items.is_empty())
        .then(|| place_legend(&shared_items, WIDTH - PAD - shared_w, grid_top));
    let height = legend
        .as_ref()
        .map_or(y, |l| y.max(l.rect.bottom() + PAD))
        .ceil();
    Layout {
        width: WIDTH,
        height,
        title: (title, title_baseline),
        panels,
        legend,
        x_label: (x_label_centre, x_label_baseline),
    }
}

/// A panel's legend entries: its lines, then its references, then the figure's bands.
fn legend_items(figure: &Figure, p: &Panel) -> Vec<(Swatch, String)> {
    let mut items: Vec<(Swatch, String)> = p
        .lines
        .iter()
        .map(|l| (Swatch::Line(l.style), l.label.clone()))
        .collect();
    items.extend(
        p.references
            .iter()
            .enumerate()
            .map(|(i, r)| (Swatch::Reference(i), r.label.clone())),
    );
    items.extend(figure.bands.iter().map(|b| (Swatch::Band, b.label.clone())));
    items
}

fn legend_height(items: &[(Swatch, String)]) -> f64 {
    if items.is_empty() {
        return 0.0;
    }
    let lines: usize = items
        .iter()
        .map(|(_, t)| wrap(t, LEGEND_SIZE, LEGEND_TEXT_MAX).len())
        .sum();
    2.0 * LEGEND_PAD + lines as f64 * LEGEND_LINE + (items.len() - 1) as f64 * ENTRY_GAP
}

fn place_legend(items: &[(Swatch, String)], x: f64, y: f64) -> Legend {
    let mut entries = Vec::with_capacity(items.len());
    let mut at = y + LEGEND_PAD + LEGEND_SIZE * 0.85;
    let mut width: f64 = 0.0;
    for (swatch, text) in items {
        let lines = wrap(text, LEGEND_SIZE, LEGEND_TEXT_MAX);
        width = lines
            .iter()
            .map(|l| font::width(l, LEGEND_SIZE))
            .fold(width, f64::max);
        let n = lines.len() as f64;
        entries.push(LegendEntry {
            swatch: swatch.clone(),
            lines,
            y: at,
        });
        at += n * LEGEND_LINE + ENTRY_GAP;
    }
    Legend {
        rect: Rect {
            x,
            y,
            w: SWATCH + width + 2.0 * LEGEND_PAD,
            h: legend_height(items),
        },
        entries,
    }
}

/// The marks' names in rows (0 nearest the data) so that no two of a row overlap; a name
/// that fits in no row is left out.
fn place_names(figure: &Figure, x: &Scale) -> Vec<(f64, usize, String)> {
    let mut ends = [f64::NEG_INFINITY; MARK_ROWS];
    let mut marks: Vec<_> = figure
        .marks
        .iter()
        .filter(|m| m.x >= x.data.0 && m.x <= x.data.1)
        .collect();
    marks.sort_by(|a, b| a.x.total_cmp(&b.x));
    let mut out = Vec::new();
    for m in marks {
        let px = x.at(m.x);
        let half = font::width(&m.name, MARK_SIZE) / 2.0;
        if let Some(r) = (0..MARK_ROWS).find(|&r| px - half > ends[r] + 3.0) {
            ends[r] = px + half;
            out.push((px, r, m.name.clone()));
        }
    }
    // Row 0 is written lowest (nearest the panel): flip to top-down order.
    let used = out.iter().map(|(_, r, _)| r + 1).max().unwrap_or(0);
    out.into_iter()
        .map(|(px, r, n)| (px, used - 1 - r, n))
        .collect()
}

/// The x limits: fixed, or the data's (lines, bands, marks), padded when lines carry
/// markers so that none is cut by the frame.
fn x_range(figure: &Figure) -> (f64, f64) {
    if let Some(r) = figure.x_range {
        return r;
    }
    let values = figure
        .panels
        .iter()
        .flat_map(|p| p.lines.iter().flat_map(|l| l.points.iter().map(|q| q.0)))
        .chain(figure.bands.iter().flat_map(|b| [b.x.0, b.x.1]))
        .chain(figure.marks.iter().map(|m| m.x));
    let (lo, hi) = extent(values);
    let markers = figure
        .panels
        .iter()
        .any(|p| p.lines.iter().any(|l| l.style.marker.is_some()));
    let pad = if markers { 0.03 * (hi - lo) } else { 0.0 };
    (lo - pad, hi + pad)
}

/// Each panel's y limits: fixed, or its data's padded (and, for small multiples with
/// `shared_y`, the union of the panels').
fn y_ranges(figure: &Figure) -> Vec<(f64, f64)> {
    let own = |p: &Panel| {
        let values = p
            .lines
            .iter()
            .flat_map(|l| l.points.iter().map(|q| q.1))
            .chain(p.references.iter().flat_map(|r| r.y.iter().copied()))
            .chain(p.y_includes_zero.then_some(0.0));
        let (lo, hi) = extent(values);
        let pad = 0.06 * (hi - lo);
        (lo - pad, hi + pad)
    };
    let ranges: Vec<(f64, f64)> = figure
        .panels
        .iter()
        .map(|p| p.y_range.unwrap_or_else(|| own(p)))
        .collect();
    if figure.shared_y && figure.panels.iter().all(|p| p.y_range.is_none()) {
        let all = ranges
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |a, r| {
                (a.0.min(r.0), a.1.max(r.1))
            });
        vec![all; ranges.len()]
    } else {
        ranges
    }
}

/// The finite extent of `values`, widened when it is a single value.
fn extent(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo <= 1e-12 * lo.abs().max(hi.abs()).max(1e-300) {
        let half = if lo == 0.0 { 1.0 } else { 0.1 * lo.abs() };
        return (lo - half, hi + half);
    }
    (lo, hi)
}

/// Ticks at 1, 2 or 5 times a power of ten, about six over the range, labelled with the
/// decimals their step needs and a true minus sign.
pub fn ticks((lo, hi): (f64, f64)) -> Vec<(f64, String)> {
    let raw = (hi - lo) / 6.0;
    if !(raw.is_finite() && raw > 0.0) {
        return Vec::new();
    }
    let power = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0]
        .into_iter()
        .map(|m| m * power)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * power);
    let decimals = (0..=10)
        .find(|&d| {
            let scaled = step * 10f64.powi(d);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.max(1.0)
        })
        .unwrap_or(10) as usize;
    let first = (lo / step).ceil() as i64;
    let last = (hi / step).floor() as i64;
    (first..=last)
        .map(|k| {
            let v = k as f64 * step;
            let text = format!("{:.*}", decimals.min(10), if v == 0.0 { 0.0 } else { v });
            (v, text.replace('-', "\u{2212}"))
        })
        .collect()
}

/// `text` in lines no wider than `max` [px] at `size`, broken at spaces (a word wider
/// than `max` is broken where it must).
pub fn wrap(text: &str, size: f64, max: f64) -> Vec<String> {
    let mut lines = Vec::new();
    let mut line = String::new();
    for word in text.split_whitespace() {
        let candidate = if line.is_empty() {
            word.to_owned()
        } else {
            format!("{line} {word}")
        };
        if font::width(&candidate, size) <= max {
            line = candidate;
            continue;
        }
        if !line.is_empty() {
            lines.push(std::mem::take(&mut line));
        }
        for c in word.chars() {
            line.push(c);
            if font::width(&line, size) > max && line.chars().count() > 1 {
                let last = line.pop().unwrap_or(c);
                lines.push(std::mem::take(&mut line));
                line.push(last);
            }
        }
    }
    if !line.is_empty() || lines.is_empty() {
        lines.push(line);
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_fall_on_round_numbers_inside_the_range() {
        let t = ticks((-0.13, 0.92));
        let values: Vec<f64> = t.iter().map(|(v, _)| *v).collect();
        assert_eq!(values.len(), 5);
        assert!(values[0].abs() < 1e-12 && (values[4] - 0.8).abs() < 1e-12);
        assert_eq!(t[1].1, "0.2");
        let t = ticks((-1330.0 * 0.03, 1330.0 * 1.03));
        assert_eq!(t.first().unwrap().1, "0");
        assert_eq!(t.last().unwrap().1, "1250");
        assert_eq!(ticks((0.0, 1.4))[1].1, "0.25");
        assert_eq!(ticks((-2.5, -0.5))[0].1, "\u{2212}2.5");
    }

    #[test]
    fn long_legend_text_wraps_within_its_width() {
        let text = "bus — El Centro 1940 (Imperial Valley), component 180 on Example cable-stayed bridge, from 0 m";
        let lines = wrap(text, LEGEND_SIZE, LEGEND_TEXT_MAX);
        assert!(lines.len() >= 2, "{lines:?}");
        for l in &lines {
            assert!(font::width(l, LEGEND_SIZE) <= LEGEND_TEXT_MAX, "{l}");
        }
        assert_eq!(lines.join(" "), text);
    }
}
