//! Figure library tests: ticks and colours against known values, SVG structure and geometry
//! parsed back with roxmltree, PNG decoded with png, and clear errors for bad input.

use proptest::prelude::*;
use sweep::plot::colormap::{category_color, lightness, viridis_unit, MASKED};
use sweep::plot::ticks::{format_log_tick, format_tick, log_ticks, nice_ticks};
use sweep::plot::{
    viridis, Disk, DiskSnapshot, Extent, Figure, LegendPosition, LinePlot, LineStyle, Marker,
    PhaseDiagram, PhasePoint, PlotError, Point, Rgb, ScalarMap, Series, VectorMap,
};

// ---------------------------------------------------------------------------------------------
// Helpers

fn parse(svg: &str) -> roxmltree::Document<'_> {
    roxmltree::Document::parse(svg).unwrap_or_else(|e| panic!("SVG does not parse: {e}\n{svg}"))
}

fn with_class<'a, 'i>(
    doc: &'a roxmltree::Document<'i>,
    class: &str,
) -> Vec<roxmltree::Node<'a, 'i>> {
    doc.descendants()
        .filter(|n| n.is_element() && n.attribute("class") == Some(class))
        .collect()
}

fn count(svg: &str, class: &str) -> usize {
    with_class(&parse(svg), class).len()
}

fn attr(node: &roxmltree::Node, name: &str) -> f64 {
    node.attribute(name)
        .unwrap_or_else(|| panic!("no `{name}` on {node:?}"))
        .parse()
        .unwrap()
}

fn first_point(points: &str) -> (f64, f64) {
    let (x, y) = points.split(' ').next().unwrap().split_once(',').unwrap();
    (x.parse().unwrap(), y.parse().unwrap())
}

/// All `<text>` contents of the document.
fn texts(svg: &str) -> Vec<String> {
    parse(svg)
        .descendants()
        .filter(|n| n.has_tag_name("text"))
        .map(|n| n.text().unwrap_or("").to_string())
        .collect()
}

struct Image {
    width: u32,
    height: u32,
    rgba: Vec<u8>,
}

impl Image {
    fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        self.rgba[i..i + 4].try_into().unwrap()
    }

    /// Pixels in [x0, x1) × [y0, y1) darker than mid-grey.
    fn dark_pixels(&self, (x0, x1): (u32, u32), (y0, y1): (u32, u32)) -> usize {
        let mut n = 0;
        for y in y0..y1.min(self.height) {
            for x in x0..x1.min(self.width) {
                let [r, g, b, _] = self.pixel(x, y);
                if (r as u32 + g as u32 + b as u32) < 3 * 128 {
                    n += 1;
                }
            }
        }
        n
    }
}

fn decode(png_bytes: &[u8]) -> Image {
    let decoder = png::Decoder::new(png_bytes);
    let mut reader = decoder.read_info().expect("PNG header decodes");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG frame decodes");
    assert_eq!(
        info.color_type,
        png::ColorType::Rgba,
        "tiny-skia writes RGBA"
    );
    assert_eq!(info.bit_depth, png::BitDepth::Eight);
    buf.truncate(info.buffer_size());
    Image {
        width: info.width,
        height: info.height,
        rgba: buf,
    }
}

fn svg_size(svg: &str) -> (f64, f64) {
    let doc = parse(svg);
    let root = doc.root_element();
    (attr(&root, "width"), attr(&root, "height"))
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

fn rgb_close(a: Rgb, b: Rgb, tol: u8) -> bool {
    a.0.abs_diff(b.0) <= tol && a.1.abs_diff(b.1) <= tol && a.2.abs_diff(b.2) <= tol
}

fn hysteresis_plot() -> LinePlot {
    let down = Series::new(
        "r decreasing",
        vec![
            Point::with_err(0.99, 0.01, 0.02),
            Point::with_err(0.96, 0.2, 0.05),
            Point::with_err(0.93, 0.5, 0.04),
            Point::with_err(0.90, 0.8, 0.03),
            Point::new(0.85, 0.9),
        ],
    )
    .with_line(LineStyle::Solid);
    let up = Series::new(
        "r increasing",
        vec![
            Point::new(0.85, 0.9),
            Point::new(0.90, 0.85),
            Point::with_err(0.93, 0.7, 0.0), // a zero error draws no bar
            Point::new(0.96, 0.1),
        ],
    )
    .with_line(LineStyle::Dashed);
    LinePlot::new(vec![down, up])
        .unwrap()
        .with_title("Φ versus r\nN = 1800, F_r = 0.36, K = 0.071")
        .with_x_label("restitution coefficient r")
        .with_y_label("circulation Φ (a.u.)")
        .with_reference_line(0.0, "Φ = 0")
        .unwrap()
}

/// A 4 × 3 map over [0, 8] × [0, 6] with values 0..12 and cells 5 and 6 masked.
fn small_scalar_map() -> ScalarMap {
    let values = (0..12)
        .map(|i| {
            if i == 5 || i == 6 {
                None
            } else {
                Some(i as f64)
            }
        })
        .collect();
    ScalarMap::new(4, 3, Extent::new(0.0, 8.0, 0.0, 6.0), values)
        .unwrap()
        .with_title("density n(x, z)\nr = 0.80, N = 1800")
        .with_x_label("x (σ)")
        .with_y_label("z (σ)")
        .with_colorbar_label("n (a.u.)")
}

// ---------------------------------------------------------------------------------------------
// Ticks

#[test]
fn nice_ticks_on_known_ranges() {
    // (lo, hi, max intervals, expected ticks, expected step)
    let cases: &[(f64, f64, usize, &[f64], f64)] = &[
        (0.0, 1.0, 5, &[0.0, 0.2, 0.4, 0.6, 0.8, 1.0], 0.2),
        (0.0, 10.0, 5, &[0.0, 2.0, 4.0, 6.0, 8.0, 10.0], 2.0),
        (-1.0, 1.0, 4, &[-1.0, -0.5, 0.0, 0.5, 1.0], 0.5),
        (
            -3.7,
            12.2,
            6,
            &[-2.0, 0.0, 2.0, 4.0, 6.0, 8.0, 10.0, 12.0],
            2.0,
        ),
        (0.9, 1.0, 5, &[0.9, 0.92, 0.94, 0.96, 0.98, 1.0], 0.02),
        (0.36, 106.0, 5, &[20.0, 40.0, 60.0, 80.0, 100.0], 20.0),
        // 750 / 6 = 125: step 100 (7.5 intervals) is nearer 6 than step 200 (3.75).
        (
            250.0,
            1000.0,
            6,
            &[300.0, 400.0, 500.0, 600.0, 700.0, 800.0, 900.0, 1000.0],
            100.0,
        ),
        // 0.5 / 4 = 0.125: step 0.1 (5 intervals) beats 0.2 (2.5); ends off the grid.
        (0.05, 0.55, 4, &[0.1, 0.2, 0.3, 0.4, 0.5], 0.1),
        (0.0, 0.003, 3, &[0.0, 0.001, 0.002, 0.003], 0.001),
    ];
    for &(lo, hi, n, expected, step) in cases {
        let t = nice_ticks(lo, hi, n).unwrap();
        assert_eq!(
            t.values, expected,
            "ticks of [{lo}, {hi}] in at most {n} intervals"
        );
        assert_eq!(t.step, step, "step of [{lo}, {hi}]");
    }
}

#[test]
fn nice_ticks_degenerate_and_bad_ranges() {
    assert_eq!(nice_ticks(2.0, 2.0, 5).unwrap().values, [2.0]);
    assert!(matches!(
        nice_ticks(f64::NAN, 1.0, 5),
        Err(PlotError::NonFinite { .. })
    ));
    assert!(matches!(
        nice_ticks(0.0, f64::INFINITY, 5),
        Err(PlotError::NonFinite { .. })
    ));
    assert!(matches!(
        nice_ticks(1.0, 0.0, 5),
        Err(PlotError::OutOfRange { .. })
    ));
}

#[test]
fn tick_labels_use_the_steps_decimals() {
    assert_eq!(format_tick(0.9, 0.02), "0.90");
    assert_eq!(format_tick(0.0, 0.5), "0.0");
    assert_eq!(format_tick(-0.5, 0.5), "-0.5");
    assert_eq!(format_tick(100.0, 50.0), "100");
    assert_eq!(format_tick(1e-5, 1e-5), "1e-5");
    assert_eq!(format_tick(2.5e6, 5e5), "2.5e6");
    assert_eq!(format_log_tick(0.01), "0.01");
    assert_eq!(format_log_tick(100.0), "100");
    assert_eq!(format_log_tick(2.0), "2");
    assert_eq!(format_log_tick(1e5), "1e5");
    assert_eq!(format_log_tick(1e-4), "1e-4");
}

#[test]
fn log_ticks_on_known_ranges() {
    // Decades when the range holds two or more.
    assert_eq!(
        log_ticks(0.1, 1000.0).unwrap().values,
        [0.1, 1.0, 10.0, 100.0, 1000.0]
    );
    assert_eq!(log_ticks(0.36, 106.0).unwrap().values, [1.0, 10.0, 100.0]);
    // 1-2-5 × 10^k within one decade.
    assert_eq!(
        log_ticks(1.5, 60.0).unwrap().values,
        [2.0, 5.0, 10.0, 20.0, 50.0]
    );
    // Too narrow for 1-2-5: linear 1-2-5 ticks.
    assert_eq!(log_ticks(2.0, 9.0).unwrap().values, [2.0, 4.0, 6.0, 8.0]);
    // Twenty decades are thinned to at most ~8 labels, still powers of ten.
    let wide = log_ticks(1e-10, 1e10).unwrap().values;
    assert!(wide.len() <= 8 && wide.len() >= 5, "{wide:?}");
    assert!(wide
        .iter()
        .all(|v| close(v.log10(), v.log10().round(), 1e-9)));
    assert!(matches!(
        log_ticks(-1.0, 10.0),
        Err(PlotError::OutOfRange { .. })
    ));
    assert!(matches!(
        log_ticks(0.0, 10.0),
        Err(PlotError::OutOfRange { .. })
    ));
    assert!(matches!(
        log_ticks(1.0, f64::NAN),
        Err(PlotError::NonFinite { .. })
    ));
}

proptest! {
    /// For any range: ticks inside, evenly spaced by a 1-2-5 step, and span / step within
    /// [4/7 n, 10/7 n] (the bounds of the nearest-count rule), so the count is bounded and,
    /// for n ≥ 2, the range spans more than one step and holds at least one tick.
    #[test]
    fn nice_ticks_properties(lo in -1e6f64..1e6, span in 1e-3f64..1e6, n in 1usize..12) {
        let hi = lo + span;
        let t = nice_ticks(lo, hi, n).unwrap();
        let intervals = span / t.step;
        let n = n as f64;
        prop_assert!(
            intervals >= 4.0 / 7.0 * n - 1e-6 && intervals <= 10.0 / 7.0 * n + 1e-6,
            "{intervals} intervals for n = {n}"
        );
        prop_assert!(t.values.len() as f64 <= intervals + 1.0 + 1e-6);
        if n >= 2.0 {
            prop_assert!(!t.values.is_empty());
        }
        let mantissa = t.step / 10f64.powf(t.step.log10().floor());
        prop_assert!([1.0, 2.0, 5.0].iter().any(|m| close(mantissa, *m, 1e-9)), "step {}", t.step);
        for w in t.values.windows(2) {
            prop_assert!(close(w[1] - w[0], t.step, t.step * 1e-6));
        }
        for v in &t.values {
            prop_assert!(*v >= lo - t.step * 1e-6 && *v <= hi + t.step * 1e-6);
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Colours

#[test]
fn viridis_matches_the_reference_table_at_key_points() {
    // matplotlib's viridis: #440154 at 0, #21918c at 0.5, #fde725 at 1. The polynomial fit is
    // within 4/255 of these (its published maximum error is ~0.01).
    assert!(
        rgb_close(viridis(0.0), Rgb(0x44, 0x01, 0x54), 4),
        "{}",
        viridis(0.0)
    );
    assert!(
        rgb_close(viridis(0.5), Rgb(0x21, 0x91, 0x8c), 4),
        "{}",
        viridis(0.5)
    );
    assert!(
        rgb_close(viridis(1.0), Rgb(0xfd, 0xe7, 0x25), 4),
        "{}",
        viridis(1.0)
    );
    assert_eq!(viridis(-3.0), viridis(0.0));
    assert_eq!(viridis(7.0), viridis(1.0));
    assert_eq!(viridis(f64::NAN), viridis(0.0));
}

#[test]
fn viridis_lightness_increases_monotonically() {
    // Before 8-bit rounding: strictly increasing on a fine grid.
    let exact: Vec<f64> = (0..=1000)
        .map(|k| lightness(viridis_unit(k as f64 / 1000.0)))
        .collect();
    for (k, w) in exact.windows(2).enumerate() {
        assert!(
            w[1] > w[0],
            "L* drops between t = {k}/1000 and {}/1000: {} → {}",
            k + 1,
            w[0],
            w[1]
        );
    }
    // After rounding: never down by more than quantisation (0.1 L*, a tenth of a visible step).
    let rounded: Vec<f64> = (0..=255)
        .map(|k| viridis(k as f64 / 255.0).lightness())
        .collect();
    for (k, w) in rounded.windows(2).enumerate() {
        assert!(
            w[1] > w[0] - 0.1,
            "8-bit L* drops between {k}/255 and {}/255: {} → {}",
            k + 1,
            w[0],
            w[1]
        );
    }
    let coarse: Vec<f64> = (0..=16)
        .map(|k| viridis(k as f64 / 16.0).lightness())
        .collect();
    for w in coarse.windows(2) {
        assert!(
            w[1] > w[0] + 2.0,
            "L* steps must be visible: {} → {}",
            w[0],
            w[1]
        );
    }
    assert!(
        rounded[0] < 20.0 && rounded[255] > 85.0,
        "dark-to-light: {} .. {}",
        rounded[0],
        rounded[255]
    );
}

#[test]
fn lightness_of_black_white_and_grey() {
    assert!(close(Rgb(0, 0, 0).lightness(), 0.0, 1e-9));
    assert!(close(Rgb(255, 255, 255).lightness(), 100.0, 1e-6));
    // sRGB 119 is the textbook mid-grey, L* ≈ 50.
    assert!(close(Rgb(119, 119, 119).lightness(), 50.0, 0.5));
}

#[test]
fn masked_grey_is_not_a_colormap_colour() {
    for k in 0..=255 {
        assert!(
            !rgb_close(viridis(k as f64 / 255.0), MASKED, 20),
            "viridis({k}/255) looks masked"
        );
    }
}

// ---------------------------------------------------------------------------------------------
// SVG structure

#[test]
fn every_figure_escapes_its_text_and_parses_as_xml() {
    let evil = "a<b & \"c\" 'd'> \u{7}";
    let map = small_scalar_map()
        .with_title(evil)
        .with_colorbar_label(evil);
    let quiver = VectorMap::new(
        1,
        1,
        Extent::new(0.0, 1.0, 0.0, 1.0),
        vec![Some([1.0, 0.0])],
    )
    .unwrap()
    .with_title(evil)
    .with_velocity_unit(evil);
    let disks = DiskSnapshot::new(
        Extent::new(0.0, 1.0, 0.0, 1.0),
        vec![Disk {
            x: 0.5,
            z: 0.5,
            diameter: 0.1,
            species: 0,
        }],
    )
    .unwrap()
    .with_x_label(evil);
    let lines = hysteresis_plot().with_y_label(evil);
    let phase = PhaseDiagram::new(vec![PhasePoint {
        x: 1.0,
        y: 1.0,
        category: 0,
    }])
    .unwrap()
    .with_category_name(0, evil)
    .with_legend_title(evil);
    let svgs = [
        map.to_svg(),
        quiver.to_svg(),
        disks.to_svg(),
        lines.to_svg(),
        phase.to_svg(),
    ];
    for svg in &svgs {
        let t = texts(svg);
        assert!(
            t.iter().any(|s| s.contains("a<b & \"c\" 'd'> \u{FFFD}")),
            "the label round-trips through XML escaping: {t:?}"
        );
    }
}

#[test]
fn heat_map_colours_present_cells_and_greys_masked_ones() {
    let svg = small_scalar_map().to_svg();
    let doc = parse(&svg);
    let cells = with_class(&doc, "cell");
    let masked = with_class(&doc, "masked");
    assert_eq!(cells.len(), 10);
    assert_eq!(masked.len(), 2);
    for m in &masked {
        assert_eq!(
            m.attribute("fill"),
            Some(MASKED.hex().as_str()),
            "masked cells are grey"
        );
    }
    // Present entries 0..12 without 5 and 6 hold their own index as value; range 0..11.
    let present: Vec<usize> = (0..12).filter(|i| *i != 5 && *i != 6).collect();
    for (c, &v) in cells.iter().zip(&present) {
        let expected = viridis(v as f64 / 11.0).hex();
        assert_eq!(
            c.attribute("fill"),
            Some(expected.as_str()),
            "cell of value {v}"
        );
    }
    // Value 0 (cell 0) is the darkest end, value 11 (cell 11) the brightest.
    assert_eq!(
        cells[0].attribute("fill"),
        Some(viridis(0.0).hex().as_str())
    );
    assert_eq!(
        cells.last().unwrap().attribute("fill"),
        Some(viridis(1.0).hex().as_str())
    );
    // Geometry: masked entries 5 and 6 are (ix, iz) = (1, 1) and (2, 1): the middle row, and
    // no coloured cell sits where a masked one is.
    let pos = |n: &roxmltree::Node| (attr(n, "x"), attr(n, "y"));
    let xs: Vec<f64> = cells.iter().take(4).map(|c| attr(c, "x")).collect(); // bottom row
    let row_ys: Vec<f64> = [0, 4, 8]
        .iter()
        .map(|&i| attr(&cells[i.min(cells.len() - 1)], "y"))
        .collect();
    assert!(
        row_ys[0] > row_ys[1],
        "row 0 (bottom) is drawn lower than row 1"
    );
    assert!(close(pos(&masked[0]).0, xs[1], 0.02) && close(pos(&masked[1]).0, xs[2], 0.02));
    let middle_row_y = attr(&cells[4], "y"); // entry 4 = (0, 1)
    assert!(close(pos(&masked[0]).1, middle_row_y, 0.02));
    for c in &cells {
        for m in &masked {
            assert!(!(close(pos(c).0, pos(m).0, 0.02) && close(pos(c).1, pos(m).1, 0.02)));
        }
    }
    // The colour bar's gradient is viridis and its ticks span the data range 0..11.
    assert!(svg.contains(&viridis(0.0).hex()) && svg.contains("url(#viridis-bar)"));
    let t = texts(&svg);
    for label in [
        "0",
        "2",
        "10",
        "n (a.u.)",
        "x (σ)",
        "z (σ)",
        "density n(x, z)",
        "r = 0.80, N = 1800",
    ] {
        assert!(
            t.iter().any(|s| s == label),
            "missing text `{label}` in {t:?}"
        );
    }
}

#[test]
fn heat_map_colour_range_can_be_fixed() {
    let map = small_scalar_map().with_colour_range(0.0, 22.0).unwrap();
    assert_eq!(map.colour_range(), (0.0, 22.0));
    let svg = map.to_svg();
    let doc = parse(&svg);
    let cells = with_class(&doc, "cell");
    // Value 11 is now mid-range.
    assert_eq!(
        cells.last().unwrap().attribute("fill"),
        Some(viridis(0.5).hex().as_str())
    );
    assert!(small_scalar_map().with_colour_range(1.0, 1.0).is_err());
    assert!(small_scalar_map().with_colour_range(f64::NAN, 1.0).is_err());
}

/// A 5 × 4 field over [0, 10] × [0, 6] (dx = 2, dz = 1.5): masked cells 0, 7, 19, a resting
/// cell 3, the fastest cell 12 with |v| = 2.5, and cell 13 at half that speed.
fn small_vector_map() -> VectorMap {
    let values = (0..20)
        .map(|i| match i {
            0 | 7 | 19 => None,
            3 => Some([0.0, 0.0]),
            12 => Some([1.5, 2.0]),
            13 => Some([0.0, -1.25]),
            _ => Some([0.3, 0.1 * i as f64 / 20.0]),
        })
        .collect();
    VectorMap::new(5, 4, Extent::new(0.0, 10.0, 0.0, 6.0), values)
        .unwrap()
        .with_title("velocity field, r = 0.96")
        .with_velocity_unit("σ/t₀")
        .with_x_label("x (σ)")
        .with_y_label("z (σ)")
}

struct Arrow {
    tail: (f64, f64),
    tip: (f64, f64),
}

impl Arrow {
    fn length(&self) -> f64 {
        (self.tip.0 - self.tail.0).hypot(self.tip.1 - self.tail.1)
    }

    fn middle(&self) -> (f64, f64) {
        (
            (self.tip.0 + self.tail.0) / 2.0,
            (self.tip.1 + self.tail.1) / 2.0,
        )
    }
}

fn arrows(svg: &str) -> Vec<Arrow> {
    let doc = parse(svg);
    with_class(&doc, "arrow")
        .iter()
        .map(|g| {
            let line = g
                .children()
                .find(|n| n.has_tag_name("line"))
                .expect("arrow shaft");
            let head = g
                .children()
                .find(|n| n.has_tag_name("polygon"))
                .expect("arrow head");
            Arrow {
                tail: (attr(&line, "x1"), attr(&line, "y1")),
                tip: first_point(head.attribute("points").unwrap()),
            }
        })
        .collect()
}

#[test]
fn vector_map_draws_one_arrow_per_moving_unmasked_cell() {
    let map = small_vector_map();
    let svg = map.to_svg();
    // 20 cells − 3 masked − 1 at rest.
    assert_eq!(arrows(&svg).len(), 16);
    assert_eq!(count(&svg, "masked"), 3);
    assert!(close(map.v_max(), 2.5, 1e-12));
    let t = texts(&svg);
    assert!(
        t.iter().any(|s| s.contains("v_max = 2.50 σ/t₀")),
        "v_max is stated in the title: {t:?}"
    );
}

#[test]
fn longest_arrow_is_one_grid_spacing() {
    let a = arrows(&small_vector_map().to_svg());
    // Arrows are centred on their cells: recover the pixel grid spacing from the middles of
    // arrows in neighbouring cells. Arrow k is cell k in order, skipping cells 0, 3, 7, 19.
    let cells: Vec<usize> = (0..20).filter(|i| ![0, 3, 7, 19].contains(i)).collect();
    let at = |cell: usize| &a[cells.iter().position(|&c| c == cell).unwrap()];
    let dx_px = at(2).middle().0 - at(1).middle().0; // cells (1,0) and (2,0)
    let dz_px = at(1).middle().1 - at(6).middle().1; // cells (1,0) and (1,1): up is −y
    assert!(
        close(dx_px / dz_px, 2.0 / 1.5, 0.01),
        "equal aspect: dx/dz = {}",
        dx_px / dz_px
    );
    let spacing = dx_px.min(dz_px);
    let longest = a.iter().map(Arrow::length).fold(0.0, f64::max);
    assert!(
        close(longest, spacing, 0.05),
        "longest arrow {longest} px vs grid spacing {spacing} px"
    );
    // The fastest cell (12) carries it; cell 13 at half the speed is half as long, pointing down.
    assert!(close(at(12).length(), spacing, 0.05));
    assert!(close(at(13).length(), spacing / 2.0, 0.05));
    assert!(at(13).tip.1 > at(13).tail.1, "vz < 0 points down the page");
    // Cell 12 has (vx, vz) = (1.5, 2) → right and up, slope 4/3.
    let (ddx, ddy) = (at(12).tip.0 - at(12).tail.0, at(12).tail.1 - at(12).tip.1);
    assert!(ddx > 0.0 && close(ddy / ddx, 2.0 / 1.5, 0.02));
}

#[test]
fn all_resting_field_draws_no_arrows_and_says_v_max_is_zero() {
    let map = VectorMap::new(
        2,
        2,
        Extent::new(0.0, 2.0, 0.0, 2.0),
        vec![Some([0.0, 0.0]); 4],
    )
    .unwrap();
    let svg = map.to_svg();
    assert_eq!(arrows(&svg).len(), 0);
    assert!(texts(&svg).iter().any(|s| s.contains("v_max = 0")));
}

fn small_snapshot() -> DiskSnapshot {
    let disks = (0..7)
        .map(|i| Disk {
            x: 10.0 + 12.0 * i as f64,
            z: 5.0 + 3.0 * i as f64,
            diameter: if i % 2 == 0 { 1.0 } else { 0.8 },
            species: i % 2,
        })
        .collect();
    DiskSnapshot::new(Extent::new(0.0, 113.0, 0.0, 113.0), disks)
        .unwrap()
        .with_base(-0.5)
        .unwrap()
        .with_species_names(vec!["r₁₁ = 0.96".into(), "r₂₂ = 0.90".into()])
        .with_title("binary mixture snapshot, t = 300")
        .with_x_label("x (σ)")
        .with_y_label("z (σ)")
}

#[test]
fn disk_snapshot_draws_every_disk_to_scale() {
    let svg = small_snapshot().to_svg();
    let doc = parse(&svg);
    let disks = with_class(&doc, "disk");
    assert_eq!(disks.len(), 7);
    assert_eq!(
        disks
            .iter()
            .filter(|d| d.attribute("data-species") == Some("1"))
            .count(),
        3
    );
    // Radii in px keep the diameter ratio 0.8 : 1.
    let (r0, r1) = (attr(&disks[0], "r"), attr(&disks[1], "r"));
    assert!(close(r1 / r0, 0.8, 0.02), "radius ratio {}", r1 / r0);
    // Species differ by colour and by fill.
    assert_eq!(
        disks[0].attribute("fill"),
        Some(category_color(0).hex().as_str())
    );
    assert_eq!(disks[1].attribute("fill"), Some("none"));
    assert_eq!(
        disks[1].attribute("stroke"),
        Some(category_color(1).hex().as_str())
    );
    assert_eq!(count(&svg, "box"), 1);
    assert_eq!(count(&svg, "base"), 1);
    assert_eq!(
        count(&svg, "legend-marker"),
        2,
        "one legend row per species"
    );
    assert!(texts(&svg).iter().any(|s| s == "r₂₂ = 0.90"));
}

#[test]
fn line_plot_counts_markers_error_bars_lines_and_legend() {
    let svg = hysteresis_plot().to_svg();
    let doc = parse(&svg);
    assert_eq!(count(&svg, "marker"), 9);
    assert_eq!(
        count(&svg, "errorbar"),
        4,
        "4 positive errors; a zero error draws no bar"
    );
    assert_eq!(count(&svg, "reference-line"), 1);
    assert_eq!(count(&svg, "legend-marker"), 2);
    let lines = with_class(&doc, "series-line");
    assert_eq!(lines.len(), 2);
    assert_eq!(
        lines[0].attribute("stroke-dasharray"),
        Some("none"),
        "r decreasing: solid"
    );
    assert_eq!(
        lines[1].attribute("stroke-dasharray"),
        LineStyle::Dashed.dasharray(),
        "r increasing: dashed"
    );
    // Default markers differ between the two series (circle, then square).
    let series = with_class(&doc, "series");
    let marker_tags = |s: &roxmltree::Node| -> Vec<String> {
        s.children()
            .filter(|n| n.attribute("class") == Some("marker"))
            .map(|n| n.tag_name().name().to_string())
            .collect()
    };
    assert!(marker_tags(&series[0]).iter().all(|t| t == "circle"));
    assert!(marker_tags(&series[1]).iter().all(|t| t == "rect"));
    // An error bar spans y ± err: the 0.05 bar is 2.5× the 0.02 one.
    let bars = with_class(&doc, "errorbar");
    let height = |n: &roxmltree::Node| {
        let d = n.attribute("d").unwrap();
        let nums: Vec<f64> = d
            .split(['M', 'L', ' '])
            .filter(|s| !s.is_empty())
            .map(|s| s.parse().unwrap())
            .collect();
        (nums[3] - nums[1]).abs()
    };
    assert!(close(height(&bars[1]) / height(&bars[0]), 2.5, 0.02));
    let t = texts(&svg);
    for label in [
        "r decreasing",
        "r increasing",
        "Φ = 0",
        "Φ versus r",
        "circulation Φ (a.u.)",
    ] {
        assert!(t.iter().any(|s| s == label), "missing `{label}` in {t:?}");
    }
}

#[test]
fn line_plot_legend_can_be_hidden_and_styles_overridden() {
    let s = Series::from_xy("only", &[1.0, 2.0, 3.0], &[1.0, 4.0, 9.0])
        .unwrap()
        .with_line(LineStyle::None)
        .with_marker(Marker::Cross);
    let svg = LinePlot::new(vec![s])
        .unwrap()
        .with_legend(LegendPosition::Hidden)
        .to_svg();
    assert_eq!(count(&svg, "legend-marker"), 0);
    assert_eq!(count(&svg, "series-line"), 0);
    assert_eq!(count(&svg, "marker"), 3);
    assert!(parse(&svg)
        .descendants()
        .filter(|n| n.attribute("class") == Some("marker"))
        .all(|n| n.has_tag_name("path")));
}

fn phase_points() -> Vec<PhasePoint> {
    let fr = [0.1, 0.36, 1.0, 3.0, 10.0, 21.0, 50.0, 106.0, 200.0, 0.5];
    let rolls = [0, 0, 1, 1, 2, 2, 1, 0, 0, 1];
    fr.iter()
        .zip(rolls)
        .enumerate()
        .map(|(i, (&x, category))| PhasePoint {
            x,
            y: 1.0 + 10.0 * i as f64,
            category,
        })
        .collect()
}

#[test]
fn phase_diagram_has_a_marker_per_point_and_a_legend_per_category() {
    let diagram = PhaseDiagram::new(phase_points())
        .unwrap()
        .with_log_x()
        .unwrap()
        .with_title("convection phase diagram, K = 0.071")
        .with_x_label("Froude number F_r")
        .with_y_label("R")
        .with_legend_title("rolls")
        .with_category_name(0, "no convection");
    assert_eq!(diagram.categories(), [0, 1, 2]);
    let svg = diagram.to_svg();
    let doc = parse(&svg);
    let markers = with_class(&doc, "marker");
    assert_eq!(markers.len(), 10);
    assert_eq!(count(&svg, "legend-marker"), 3);
    // Points of one category share a shape; the three shapes differ.
    let tags: Vec<&str> = markers.iter().map(|n| n.tag_name().name()).collect();
    let rolls = [0, 0, 1, 1, 2, 2, 1, 0, 0, 1];
    for c in 0..3 {
        let of_c: Vec<&str> = tags
            .iter()
            .zip(rolls)
            .filter(|(_, r)| *r == c)
            .map(|(t, _)| *t)
            .collect();
        assert!(
            of_c.windows(2).all(|w| w[0] == w[1]),
            "category {c}: {of_c:?}"
        );
    }
    assert_ne!(tags[0], tags[2]);
    assert_ne!(tags[2], tags[4]);
    let t = texts(&svg);
    for label in ["no convection", "1", "2", "rolls", "0.1", "1", "10", "100"] {
        assert!(t.iter().any(|s| s == label), "missing `{label}` in {t:?}");
    }
}

#[test]
fn phase_diagram_draws_a_curve_over_its_points_and_names_it_in_the_legend() {
    let curve = Series::new(
        "theory R_c",
        vec![
            Point::new(0.1, 20.0),
            Point::new(1.0, 5.0),
            Point::new(300.0, 8.0),
        ],
    )
    .with_marker(Marker::OpenCircle);
    let diagram = PhaseDiagram::new(phase_points())
        .unwrap()
        .with_log_x()
        .unwrap()
        .with_curve(curve)
        .unwrap();
    let svg = diagram.to_svg();
    let doc = parse(&svg);
    let line = &with_class(&doc, "curve-line")[0];
    let pts: Vec<&str> = line.attribute("points").unwrap().split(' ').collect();
    assert_eq!(pts.len(), 3);
    assert_eq!(count(&svg, "curve-marker"), 3);
    // The curve's point at F_r = 1 sits at the x tick `1`.
    let tick_1 = with_class(&doc, "tick-label")
        .into_iter()
        .find(|n| n.text() == Some("1") && n.attribute("text-anchor") == Some("middle"))
        .unwrap();
    let (cx, _) = first_point(pts[1]);
    assert!((cx - attr(&tick_1, "x")).abs() < 0.5, "{cx} vs the tick");
    // The x range grew to take the curve's F_r = 300 (past the points' 200): its last point
    // lies inside the frame, right of the tick `100`.
    let (x300, _) = first_point(pts[2]);
    let tick_100 = with_class(&doc, "tick-label")
        .into_iter()
        .find(|n| n.text() == Some("100") && n.attribute("text-anchor") == Some("middle"))
        .unwrap();
    assert!(x300 > attr(&tick_100, "x"));
    assert!(texts(&svg).iter().any(|s| s == "theory R_c"));
    assert_eq!(count(&svg, "legend-marker"), 4);
    // A curve point <= 0 on a log axis is refused by name.
    let bad = PhaseDiagram::new(phase_points())
        .unwrap()
        .with_log_x()
        .unwrap()
        .with_curve(Series::new("c", vec![Point::new(0.0, 1.0)]));
    match bad {
        Err(PlotError::OutOfRange { what, .. }) => {
            assert!(what.contains("curve \"c\" point 0 x"), "{what}")
        }
        other => panic!("expected OutOfRange, got {other:?}"),
    }
}

#[test]
fn log_axis_spaces_decades_evenly() {
    let svg = PhaseDiagram::new(phase_points())
        .unwrap()
        .with_log_x()
        .unwrap()
        .to_svg();
    let doc = parse(&svg);
    let x_of = |label: &str| {
        let n = with_class(&doc, "tick-label")
            .into_iter()
            .find(|n| n.text() == Some(label) && n.attribute("text-anchor") == Some("middle"))
            .unwrap_or_else(|| panic!("x tick `{label}`"));
        attr(&n, "x")
    };
    let (a, b, c, d) = (x_of("0.1"), x_of("1"), x_of("10"), x_of("100"));
    assert!(
        close(b - a, c - b, 0.05) && close(c - b, d - c, 0.05),
        "{a} {b} {c} {d}"
    );
    // Markers: F_r = 1 and 10 (points 2 and 4) are one decade apart.
    let markers = with_class(&doc, "marker");
    let centre_x = |n: &roxmltree::Node| match n.tag_name().name() {
        "circle" => attr(n, "cx"),
        "rect" => attr(n, "x") + attr(n, "width") / 2.0,
        _ => first_point(n.attribute("points").unwrap()).0,
    };
    assert!(close(centre_x(&markers[2]), b, 0.05));
}

// ---------------------------------------------------------------------------------------------
// PNG

#[test]
fn png_has_the_svg_size_times_scale_and_is_not_blank() {
    let plot = hysteresis_plot();
    let (w, h) = svg_size(&plot.to_svg());
    for scale in [1.0f32, 2.0] {
        let img = decode(&plot.to_png(scale).unwrap());
        assert_eq!(
            (img.width, img.height),
            (
                (w * scale as f64).ceil() as u32,
                (h * scale as f64).ceil() as u32
            )
        );
        let background = img.pixel(0, 0);
        assert_eq!(background, [255, 255, 255, 255], "white page");
        let differing = img.rgba.chunks(4).filter(|p| *p != background).count();
        assert!(
            differing > 1000,
            "only {differing} pixels differ from the background"
        );
    }
}

#[test]
fn png_text_renders_with_the_embedded_font() {
    // The title band (above the plot frame, which starts at top = 14 + 2 × 19 = 52 px) holds
    // nothing but the two title lines: if no font were found, resvg would drop the text and the
    // band would be white. Only the embedded DejaVu Sans is registered, so this holds on a
    // machine without system fonts.
    let img = decode(&hysteresis_plot().to_png(1.0).unwrap());
    let band = img.dark_pixels((0, img.width), (4, 46));
    assert!(band > 100, "title band has {band} dark pixels");
    // The same figure without a title has only white there (shifted frame aside: rows 0..10).
    let untitled = decode(&hysteresis_plot().with_title("").to_png(1.0).unwrap());
    assert_eq!(untitled.dark_pixels((0, untitled.width), (0, 10)), 0);
}

#[test]
fn png_physics_glyphs_are_real_not_placeholder_boxes() {
    // A missing glyph renders as the same .notdef box whatever the character, so two titles
    // made of different missing characters would give identical images (the 2017 Noto Sans
    // first tried here failed on the subscripts and on ⟨ ⟩).
    let render =
        |title: &str| decode(&hysteresis_plot().with_title(title).to_png(1.0).unwrap()).rgba;
    let pairs = [
        ("r₁₁", "r₂₂"),
        ("σ²", "σ³"),
        ("⟨v⟩", "⟩v⟨"),
        ("∇T", "∂T"),
        ("Φ ≤ 1", "Φ ≥ 1"),
        ("√g", "±g"),
    ];
    for (a, b) in pairs {
        assert_ne!(
            render(a),
            render(b),
            "`{a}` and `{b}` render alike: a glyph is missing"
        );
    }
}

#[test]
fn png_heat_map_shows_grey_masked_cells_and_viridis_cells() {
    let map = small_scalar_map();
    let svg = map.to_svg();
    let doc = parse(&svg);
    let scale = 2.0;
    let img = decode(&map.to_png(scale as f32).unwrap());
    let centre = |n: &roxmltree::Node| {
        let x = (attr(n, "x") + attr(n, "width") / 2.0) * scale;
        let y = (attr(n, "y") + attr(n, "height") / 2.0) * scale;
        (x as u32, y as u32)
    };
    for m in with_class(&doc, "masked") {
        let (x, y) = centre(&m);
        let [r, g, b, _] = img.pixel(x, y);
        assert!(
            rgb_close(Rgb(r, g, b), MASKED, 2),
            "masked cell pixel {:?}",
            (r, g, b)
        );
    }
    let cells = with_class(&doc, "cell");
    let (x, y) = centre(&cells[0]);
    let [r, g, b, _] = img.pixel(x, y);
    assert!(
        rgb_close(Rgb(r, g, b), viridis(0.0), 2),
        "lowest cell pixel {:?}",
        (r, g, b)
    );
}

#[test]
fn png_rejects_bad_scales() {
    let plot = hysteresis_plot();
    for scale in [0.0f32, -1.0, f32::NAN, f32::INFINITY, 1e4] {
        let err = plot.to_png(scale).unwrap_err();
        assert!(
            matches!(err, PlotError::Scale { .. }),
            "scale {scale}: {err}"
        );
    }
}

#[test]
fn every_figure_rasterises() {
    let pngs = [
        small_scalar_map().to_png(1.0),
        small_vector_map().to_png(1.0),
        small_snapshot().to_png(1.0),
        PhaseDiagram::new(phase_points())
            .unwrap()
            .with_log_x()
            .unwrap()
            .to_png(1.0),
    ];
    for png in pngs {
        let img = decode(&png.unwrap());
        assert!(img.rgba.chunks(4).any(|p| p != [255, 255, 255, 255]));
    }
}

// ---------------------------------------------------------------------------------------------
// Bad input: clear errors, never a panic

fn message(r: Result<impl std::fmt::Debug, PlotError>) -> String {
    r.unwrap_err().to_string()
}

#[test]
fn bad_scalar_maps_are_rejected_with_the_offending_input_named() {
    let e = Extent::new(0.0, 1.0, 0.0, 1.0);
    let cases: Vec<(Result<ScalarMap, PlotError>, &str)> = vec![
        (
            ScalarMap::new(2, 2, e, vec![Some(1.0); 3]),
            "has 3 entries, expected 4",
        ),
        (ScalarMap::new(0, 2, e, vec![]), "is empty"),
        (
            ScalarMap::new(2, 1, e, vec![Some(1.0), Some(f64::NAN)]),
            "cell (ix = 1, iz = 0)` is NaN",
        ),
        (ScalarMap::new(1, 1, e, vec![None]), "every cell is masked"),
        (
            ScalarMap::new(1, 1, Extent::new(1.0, 0.0, 0.0, 1.0), vec![Some(1.0)]),
            "extent.x1` = 0 is out of range: must exceed x0",
        ),
        (
            ScalarMap::new(
                1,
                1,
                Extent::new(0.0, 1.0, 0.0, f64::INFINITY),
                vec![Some(1.0)],
            ),
            "extent.z1` is inf",
        ),
    ];
    for (result, expected) in cases {
        let m = message(result);
        assert!(m.contains(expected), "`{m}` should contain `{expected}`");
    }
}

#[test]
fn bad_vector_maps_disks_lines_and_phase_points_are_rejected() {
    let e = Extent::new(0.0, 1.0, 0.0, 1.0);
    let disk = |x: f64, diameter: f64| Disk {
        x,
        z: 0.5,
        diameter,
        species: 0,
    };
    let cases: Vec<(String, &str)> = vec![
        (
            message(VectorMap::new(1, 1, e, vec![Some([f64::INFINITY, 0.0])])),
            "vx at cell (ix = 0, iz = 0)` is inf",
        ),
        (
            message(VectorMap::new(1, 2, e, vec![None, None])),
            "every cell is masked",
        ),
        (
            message(VectorMap::new(2, 2, e, vec![])),
            "has 0 entries, expected 4",
        ),
        (
            message(DiskSnapshot::new(e, vec![])),
            "`disk snapshot disks` is empty",
        ),
        (
            message(DiskSnapshot::new(
                e,
                vec![disk(0.5, 1.0), disk(f64::NAN, 1.0)],
            )),
            "`disk 1 x` is NaN",
        ),
        (
            message(DiskSnapshot::new(e, vec![disk(0.5, 0.0)])),
            "`disk 0 diameter` = 0 is out of range",
        ),
        (
            message(
                DiskSnapshot::new(e, vec![disk(0.5, 1.0)])
                    .unwrap()
                    .with_base(f64::NAN),
            ),
            "`base position` is NaN",
        ),
        (
            message(LinePlot::new(vec![])),
            "`line plot series` is empty",
        ),
        (
            message(LinePlot::new(vec![Series::new("a", vec![])])),
            "every series is empty",
        ),
        (
            message(LinePlot::new(vec![Series::new(
                "a",
                vec![Point::new(0.0, 1.0), Point::new(1.0, f64::NAN)],
            )])),
            "`series \"a\" y[1]` is NaN",
        ),
        (
            message(LinePlot::new(vec![Series::new(
                "a",
                vec![Point::with_err(0.0, 1.0, -0.1)],
            )])),
            "y_err[0]` = -0.1 is out of range: must be ≥ 0",
        ),
        (
            message(Series::from_xy("a", &[1.0, 2.0], &[1.0])),
            "`series \"a\" y` has 1 entries, expected 2",
        ),
        (
            message(hysteresis_plot().with_reference_line(f64::NAN, "")),
            "reference line 1 y` is NaN",
        ),
        (
            message(
                LinePlot::new(vec![Series::new("a", vec![Point::new(0.0, 1.0)])])
                    .unwrap()
                    .with_log_x(),
            ),
            "a log x axis needs x > 0",
        ),
        (
            message(PhaseDiagram::new(vec![])),
            "`phase diagram points` is empty",
        ),
        (
            message(PhaseDiagram::new(vec![PhasePoint {
                x: 1.0,
                y: f64::NAN,
                category: 0,
            }])),
            "`phase point 0 y` is NaN",
        ),
        (
            message(
                PhaseDiagram::new(vec![PhasePoint {
                    x: 0.0,
                    y: 1.0,
                    category: 0,
                }])
                .unwrap()
                .with_log_x(),
            ),
            "`phase point 0 x` = 0 is out of range",
        ),
        (
            message(
                PhaseDiagram::new(vec![PhasePoint {
                    x: 1.0,
                    y: -1.0,
                    category: 0,
                }])
                .unwrap()
                .with_log_y(),
            ),
            "a log axis needs values > 0",
        ),
    ];
    for (m, expected) in cases {
        assert!(m.contains(expected), "`{m}` should contain `{expected}`");
    }
}

#[test]
fn single_point_and_constant_inputs_still_render() {
    // Degenerate but valid: one point, a constant field. The ranges are widened, not NaN.
    let one = LinePlot::new(vec![Series::new("", vec![Point::new(3.0, 3.0)])])
        .unwrap()
        .to_svg();
    assert!(!one.contains("NaN") && !one.contains("inf"));
    assert_eq!(count(&one, "marker"), 1);
    let flat = ScalarMap::new(2, 2, Extent::new(0.0, 1.0, 0.0, 1.0), vec![Some(5.0); 4])
        .unwrap()
        .to_svg();
    assert!(!flat.contains("NaN"));
    assert_eq!(count(&flat, "cell"), 4);
}

// ---------------------------------------------------------------------------------------------
// Saving

#[test]
fn save_chooses_the_format_by_extension() {
    let dir = tempfile::tempdir().unwrap();
    let plot = hysteresis_plot();
    let svg_path = dir.path().join("phi.svg");
    plot.save(&svg_path).unwrap();
    assert_eq!(std::fs::read_to_string(&svg_path).unwrap(), plot.to_svg());
    let png_path = dir.path().join("phi.PNG");
    plot.save(&png_path).unwrap();
    let img = decode(&std::fs::read(&png_path).unwrap());
    let (w, _) = svg_size(&plot.to_svg());
    assert_eq!(
        img.width,
        (w * sweep::plot::SAVE_PNG_SCALE as f64).ceil() as u32
    );
    let err = plot.save(&dir.path().join("phi.pdf")).unwrap_err();
    assert!(
        err.to_string()
            .contains("phi.pdf`: use a `.svg` or `.png` extension"),
        "{err}"
    );
    let err = plot
        .save(&dir.path().join("missing-dir/phi.svg"))
        .unwrap_err();
    assert!(matches!(err, PlotError::Io { .. }), "{err}");
}

/// Writes example figures for a person to look at: `cargo test --test plot -- --ignored`.
/// Directory: `$PLOT_EXAMPLES_DIR`, default `/tmp/plot-examples`.
#[test]
#[ignore = "writes example images outside the build tree"]
fn write_examples() {
    let dir = std::env::var("PLOT_EXAMPLES_DIR").unwrap_or_else(|_| "/tmp/plot-examples".into());
    let dir = std::path::Path::new(&dir);
    std::fs::create_dir_all(dir).unwrap();
    // A density-like field: dense near the base, a hole (masked) near the top corner.
    let (nx, nz) = (24, 24);
    let values = (0..nx * nz)
        .map(|i| {
            let (ix, iz) = ((i % nx) as f64, (i / nx) as f64);
            if ix > 19.0 && iz > 19.0 {
                None
            } else {
                Some((-(iz / 8.0)).exp() * (1.0 + 0.3 * (ix / 3.0).sin()))
            }
        })
        .collect();
    let map = ScalarMap::new(nx, nz, Extent::new(0.0, 113.0, 0.0, 113.0), values)
        .unwrap()
        .with_title("density n(x, z), time average 250 ≤ t ≤ 300\nr = 0.80, R = 159, F_r = 0.36, K = 0.071, N = 1800")
        .with_x_label("x (σ)")
        .with_y_label("z (σ)")
        .with_colorbar_label("n (a.u.)");
    map.save(&dir.join("heatmap.png")).unwrap();
    map.save(&dir.join("heatmap.svg")).unwrap();
    let plot = hysteresis_plot();
    plot.save(&dir.join("lineplot.png")).unwrap();
    plot.save(&dir.join("lineplot.svg")).unwrap();
    // Two counter-rotating rolls.
    let values = (0..nx * nz)
        .map(|i| {
            let (x, z) = (
                ((i % nx) as f64 + 0.5) / nx as f64,
                ((i / nx) as f64 + 0.5) / nz as f64,
            );
            let pi = std::f64::consts::PI;
            Some([
                (2.0 * pi * x).sin() * (pi * z).cos(),
                -2.0 * (2.0 * pi * x).cos() * (pi * z).sin(),
            ])
        })
        .collect();
    VectorMap::new(nx, nz, Extent::new(0.0, 113.0, 0.0, 113.0), values)
        .unwrap()
        .with_title("velocity field, two rolls")
        .with_velocity_unit("cm/s")
        .with_x_label("x (σ)")
        .with_y_label("z (σ)")
        .save(&dir.join("quiver.png"))
        .unwrap();
    small_snapshot().save(&dir.join("disks.png")).unwrap();
    PhaseDiagram::new(phase_points())
        .unwrap()
        .with_log_x()
        .unwrap()
        .with_title("convection phase diagram, K = 0.071")
        .with_x_label("Froude number F_r")
        .with_y_label("R")
        .with_legend_title("rolls")
        .save(&dir.join("phase.png"))
        .unwrap();
}
