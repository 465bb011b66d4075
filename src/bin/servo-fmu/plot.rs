//! The PNG plot of a run: four panels over time — position, pressures, flows, spool — in the
//! display units of modelDescription.xml (mm, bar, L/min) and the spool in % of its stroke.
//! Drawn by plotters into an RGB buffer (text by ab_glyph from the bundled DejaVu Sans, so no
//! system font is needed), written by png as an indexed-colour image when it has ≤ 256 colours.

use std::collections::HashMap;

use plotters::prelude::*;

use crate::run::Results;

const W: u32 = 1000;
const H: u32 = 1100;
/// Most points drawn per series: longer series are reduced to the min and max of each bucket.
const MAX_POINTS: usize = 2400;

const COLOURS: [RGBColor; 5] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
];

/// What to draw besides the always-present outputs.
pub struct Spec {
    pub title: String,
    /// Draw y_d (the pid_feedforward demand filter's output).
    pub show_y_d: bool,
    /// Draw q_pump and q_relief (pump supply models).
    pub show_pump: bool,
    /// valve.x_max \[m\] of the run, to draw the spool in % of its stroke.
    pub x_max: f64,
}

struct Series {
    label: String,
    values: Vec<f64>,
}

struct Panel {
    title: &'static str,
    unit: &'static str,
    series: Vec<Series>,
}

/// The min/max of each bucket, in time order, so peaks survive the reduction.
fn reduce(t: &[f64], y: &[f64]) -> Vec<(f64, f64)> {
    if t.len() <= MAX_POINTS {
        return t.iter().copied().zip(y.iter().copied()).collect();
    }
    let per = t.len().div_ceil(MAX_POINTS / 2);
    let mut out = Vec::with_capacity(MAX_POINTS + 2);
    for (tc, yc) in t.chunks(per).zip(y.chunks(per)) {
        let (mut lo, mut hi) = (0, 0);
        for (i, v) in yc.iter().enumerate() {
            if *v < yc[lo] {
                lo = i;
            }
            if *v > yc[hi] {
                hi = i;
            }
        }
        let (a, b) = if lo <= hi { (lo, hi) } else { (hi, lo) };
        out.push((tc[a], yc[a]));
        if b != a {
            out.push((tc[b], yc[b]));
        }
    }
    out
}

fn panels(r: &Results, spec: &Spec) -> Vec<Panel> {
    let col = |n: &str| r.column(n);
    let scaled = |n: &str, f: f64| col(n).map(|v| v.into_iter().map(|x| x * f).collect());
    let add = |list: &mut Vec<Series>, label: &str, values: Option<Vec<f64>>| {
        if let Some(values) = values {
            list.push(Series {
                label: label.to_string(),
                values,
            });
        }
    };
    let mut pos = vec![];
    add(&mut pos, "y", scaled("y", 1e3));
    add(&mut pos, "y_ref", scaled("y_ref", 1e3));
    if spec.show_y_d {
        add(&mut pos, "y_d", scaled("y_d", 1e3));
    }
    let mut pres = vec![];
    add(&mut pres, "p_A", scaled("p_A", 1e-5));
    add(&mut pres, "p_B", scaled("p_B", 1e-5));
    add(&mut pres, "p_supply", scaled("p_supply", 1e-5));
    let mut flow = vec![];
    add(&mut flow, "q_A", scaled("q_A", 6e4));
    add(&mut flow, "q_B", scaled("q_B", 6e4));
    add(&mut flow, "q_P", scaled("q_P", 6e4));
    if spec.show_pump {
        add(&mut flow, "q_pump", scaled("q_pump", 6e4));
        add(&mut flow, "q_relief", scaled("q_relief", 6e4));
    }
    let mut spool = vec![];
    add(&mut spool, "x_v / x_max", scaled("x_v", 100.0 / spec.x_max));
    add(&mut spool, "u_valve (command)", scaled("u_valve", 100.0));
    vec![
        Panel {
            title: "piston position",
            unit: "mm",
            series: pos,
        },
        Panel {
            title: "pressures (absolute)",
            unit: "bar",
            series: pres,
        },
        Panel {
            title: "valve flows",
            unit: "L/min",
            series: flow,
        },
        Panel {
            title: "spool",
            unit: "% of x_max",
            series: spool,
        },
    ]
}

/// A tick label without trailing zeros ("800", "0.25", "-20"; tiny values in e-notation).
fn tick(v: f64) -> String {
    if v != 0.0 && v.abs() < 1e-3 {
        return format!("{v:.1e}");
    }
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.to_string()
    }
}

fn font() -> Result<(), String> {
    static REGISTERED: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *REGISTERED.get_or_init(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .is_ok()
    });
    ok.then_some(())
        .ok_or_else(|| "the bundled DejaVu Sans font cannot be read".into())
}

/// Draws the plot into an RGB buffer of W × H.
pub fn render(r: &Results, spec: &Spec) -> Result<Vec<u8>, String> {
    font()?;
    let t = r.column("time").ok_or("no time column")?;
    if t.len() < 2 {
        return Err("fewer than two communication points: nothing to plot".into());
    }
    let (t0, t1) = (t[0], t[t.len() - 1]);
    let mut buf = vec![0u8; (W * H * 3) as usize];
    {
        let e = |e: &dyn std::fmt::Display| e.to_string();
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(|x| e(&x))?;
        let root = root
            .titled(&spec.title, ("sans-serif", 22))
            .map_err(|x| e(&x))?;
        let list = panels(r, spec);
        let areas = root.split_evenly((list.len(), 1));
        for (k, (panel, area)) in list.iter().zip(areas.iter()).enumerate() {
            let finite = panel
                .series
                .iter()
                .flat_map(|s| s.values.iter())
                .filter(|v| v.is_finite());
            let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
            let (lo, hi) = if !lo.is_finite() {
                (-1.0, 1.0)
            } else if hi - lo < 1e-12 * (1.0 + lo.abs()) {
                (lo - 1.0 - 0.05 * lo.abs(), hi + 1.0 + 0.05 * hi.abs())
            } else {
                let pad = 0.06 * (hi - lo);
                (lo - pad, hi + pad)
            };
            let last = k + 1 == list.len();
            let mut chart = ChartBuilder::on(area)
                .caption(panel.title, ("sans-serif", 17))
                .margin_left(10)
                .margin_right(20)
                .margin_top(4)
                .x_label_area_size(if last { 42 } else { 22 })
                .y_label_area_size(70)
                .build_cartesian_2d(t0..t1, lo..hi)
                .map_err(|x| e(&x))?;
            let mut mesh = chart.configure_mesh();
            mesh.light_line_style(WHITE)
                .bold_line_style(RGBColor(225, 225, 225))
                .y_desc(panel.unit)
                .x_label_formatter(&|v| tick(*v))
                .y_label_formatter(&|v| tick(*v))
                .label_style(("sans-serif", 13))
                .axis_desc_style(("sans-serif", 14));
            if last {
                mesh.x_desc("time [s]");
            }
            mesh.draw().map_err(|x| e(&x))?;
            for (i, s) in panel.series.iter().enumerate() {
                let colour = COLOURS[i % COLOURS.len()];
                let pts: Vec<(f64, f64)> = reduce(&t, &s.values)
                    .into_iter()
                    .filter(|p| p.1.is_finite())
                    .collect();
                // The first series wider, so a later one drawn over it (q_P on q_A, the
                // command on the spool) leaves it visible.
                let width = if i == 0 { 4 } else { 2 };
                chart
                    .draw_series(LineSeries::new(pts, colour.stroke_width(width)))
                    .map_err(|x| e(&x))?
                    .label(s.label.clone())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], colour.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(RGBColor(180, 180, 180))
                .label_font(("sans-serif", 13))
                .draw()
                .map_err(|x| e(&x))?;
        }
        root.present().map_err(|x| e(&x))?;
    }
    Ok(buf)
}

/// Encodes an RGB buffer as PNG: indexed colour when ≤ 256 colours, RGB otherwise.
pub fn encode_png(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>, String> {
    let mut palette: HashMap<[u8; 3], u8> = HashMap::new();
    let mut indexed = Vec::with_capacity(rgb.len() / 3);
    for px in rgb.chunks_exact(3) {
        let c = [px[0], px[1], px[2]];
        let next = palette.len();
        if next > 256 {
            break;
        }
        let i = *palette.entry(c).or_insert(next.min(255) as u8);
        indexed.push(i);
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::High);
        let data = if palette.len() <= 256 {
            let mut pal = vec![0u8; palette.len() * 3];
            for (c, &i) in &palette {
                pal[i as usize * 3..i as usize * 3 + 3].copy_from_slice(c);
            }
            enc.set_color(png::ColorType::Indexed);
            enc.set_palette(pal);
            indexed
        } else {
            enc.set_color(png::ColorType::Rgb);
            rgb.to_vec()
        };
        let mut wr = enc.write_header().map_err(|e| e.to_string())?;
        wr.write_image_data(&data).map_err(|e| e.to_string())?;
        wr.finish().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// Draws the run and writes the PNG file.
pub fn write(path: &std::path::Path, r: &Results, spec: &Spec) -> Result<(), String> {
    let rgb = render(r, spec)?;
    let bytes = encode_png(&rgb, W, H)?;
    std::fs::write(path, bytes).map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_lose_their_trailing_zeros() {
        assert_eq!(tick(800.0), "800");
        assert_eq!(tick(0.25), "0.25");
        assert_eq!(tick(-20.0), "-20");
        assert_eq!(tick(-0.0000000001), "-1.0e-10");
        assert_eq!(tick(0.0), "0");
    }

    #[test]
    fn reduction_keeps_the_extremes() {
        let t: Vec<f64> = (0..100_000).map(|k| k as f64).collect();
        let mut y = vec![0.0; t.len()];
        y[54_321] = 7.0;
        y[12_345] = -3.0;
        let r = reduce(&t, &y);
        assert!(r.len() <= MAX_POINTS + 2);
        assert!(r.contains(&(54_321.0, 7.0)) && r.contains(&(12_345.0, -3.0)));
        assert!(r.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn png_is_indexed_when_it_can_be_and_rgb_otherwise() {
        let (w, h) = (20u32, 20u32);
        let few: Vec<u8> = (0..w * h)
            .flat_map(|i| [(i % 3) as u8 * 80, 0, 0])
            .collect();
        let many: Vec<u8> = (0..w * h)
            .flat_map(|i| [(i % 256) as u8, (i / 256) as u8, 7])
            .collect();
        for (rgb, colour) in [(few, png::ColorType::Indexed), (many, png::ColorType::Rgb)] {
            let bytes = encode_png(&rgb, w, h).unwrap();
            let dec = png::Decoder::new(std::io::Cursor::new(bytes));
            let reader = dec.read_info().unwrap();
            assert_eq!(reader.info().color_type, colour);
            assert_eq!((reader.info().width, reader.info().height), (w, h));
        }
    }
}
