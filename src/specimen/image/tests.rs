//! Tests of decoding, classifying and labelling images.

use super::decode::*;
use super::label::*;
use super::*;
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;

/// A fresh scratch directory for one test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("mesofrac-image-{name}-{}", std::process::id()));
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

/// Writes a PNG of the given colour type / depth from raw sample bytes.
fn write_raw_png(path: &Path, w: u32, h: u32, color: png::ColorType, depth: png::BitDepth, data: &[u8]) {
    let file = BufWriter::new(File::create(path).unwrap());
    let mut encoder = png::Encoder::new(file, w, h);
    encoder.set_color(color);
    encoder.set_depth(depth);
    let mut writer = encoder.write_header().unwrap();
    writer.write_image_data(data).unwrap();
    writer.finish().unwrap();
}

/// Phases from a compact picture: '.' pore, 'm' mortar, 'A' aggregate; rows top first.
fn picture(rows: &[&str]) -> LabelImage {
    let (w, h) = (rows[0].len(), rows.len());
    let grey: Vec<u8> = rows
        .iter()
        .flat_map(|r| r.bytes())
        .map(|c| match c {
            b'.' => 0,
            b'm' => 128,
            b'A' => 255,
            _ => panic!("bad picture char"),
        })
        .collect();
    classify(w, h, &grey, Levels::default(), 1e-3).unwrap()
}

/// A deterministic mixed specimen: two disks of aggregate, a pore, mortar elsewhere.
fn specimen(x: f64, y: f64) -> PixelPhase {
    let inside = |cx: f64, cy: f64, r: f64| (x - cx).powi(2) + (y - cy).powi(2) < r * r;
    if inside(0.004, 0.006, 0.0025) || inside(0.0075, 0.0025, 0.0018) {
        PixelPhase::Aggregate
    } else if inside(0.002, 0.002, 0.001) {
        PixelPhase::Pore
    } else {
        PixelPhase::Mortar
    }
}

#[test]
fn png_written_reads_back() {
    let dir = scratch("png");
    let img = LabelImage::rasterize(50, 40, 0.2e-3, specimen);
    let levels = Levels { aggregate: 230, mortar: 100, pore: 7 };
    let path = dir.join("slice.png");
    img.write_png(&path, levels).unwrap();
    let names: Vec<_> = fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["slice.png"], "no temporary left");
    let (w, h, grey) = read_grey(&path).unwrap();
    assert_eq!((w, h), (50, 40));
    let expected: Vec<u8> = img.phase.iter().map(|p| [levels.pore, levels.mortar, levels.aggregate][*p as usize]).collect();
    assert_eq!(grey, expected);
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn png_colour_alpha_and_low_bit_variants() {
    let dir = scratch("png-variants");
    let p = dir.join("v.png");
    // RGB: grey pixels read exactly, a colour pixel reads as its luma.
    write_raw_png(&p, 3, 1, png::ColorType::Rgb, png::BitDepth::Eight, &[10, 10, 10, 200, 200, 200, 255, 0, 0]);
    assert_eq!(read_grey(&p).unwrap(), (3, 1, vec![10, 200, 76]));
    // RGBA: alpha ignored.
    write_raw_png(&p, 2, 1, png::ColorType::Rgba, png::BitDepth::Eight, &[50, 50, 50, 0, 128, 128, 128, 255]);
    assert_eq!(read_grey(&p).unwrap(), (2, 1, vec![50, 128]));
    // Grey + alpha: the grey channel.
    write_raw_png(&p, 2, 1, png::ColorType::GrayscaleAlpha, png::BitDepth::Eight, &[3, 9, 250, 0]);
    assert_eq!(read_grey(&p).unwrap(), (2, 1, vec![3, 250]));
    // 1-bit grey: scaled to 0 / 255 (row padded to a byte).
    write_raw_png(&p, 3, 2, png::ColorType::Grayscale, png::BitDepth::One, &[0b1010_0000, 0b0100_0000]);
    assert_eq!(read_grey(&p).unwrap(), (3, 2, vec![255, 0, 255, 0, 255, 0]));
    // 16-bit: refused with a clear message.
    write_raw_png(&p, 1, 1, png::ColorType::Grayscale, png::BitDepth::Sixteen, &[1, 2]);
    let e = read_grey(&p).unwrap_err();
    assert!(e.contains("16-bit") && e.contains("v.png"), "{e}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn pgm_p5_and_p2_read_back() {
    let dir = scratch("pgm");
    let grey: Vec<u8> = (0..12u32).map(|i| (i * 23 % 256) as u8).collect();
    let p5 = dir.join("a.pgm");
    let mut bytes = b"P5\n# a comment\n4 3\n255\n".to_vec();
    bytes.extend_from_slice(&grey);
    fs::write(&p5, &bytes).unwrap();
    assert_eq!(read_grey(&p5).unwrap(), (4, 3, grey.clone()));

    let p2 = dir.join("b.pgm");
    let mut text = String::from("P2\n4 3 # size\n255\n");
    for row in grey.chunks(4) {
        let cells: Vec<String> = row.iter().map(|v| v.to_string()).collect();
        text.push_str(&cells.join(" "));
        text.push('\n');
    }
    fs::write(&p2, text).unwrap();
    assert_eq!(read_grey(&p2).unwrap(), (4, 3, grey));

    // maxval < 255 is scaled to 0..=255.
    fs::write(&p2, "P2 3 1 2\n0 1 2\n").unwrap();
    assert_eq!(read_grey(&p2).unwrap(), (3, 1, vec![0, 128, 255]));
    // A binary raster may start with bytes that look like whitespace or '#'.
    fs::write(&p5, b"P5 2 1 255\n\n#").unwrap();
    assert_eq!(read_grey(&p5).unwrap(), (2, 1, vec![b'\n', b'#']));
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn classification_tolerates_noisy_levels() {
    let levels = Levels::default(); // 255 / 128 / 0
    let grey = [250, 255, 200, 192, 191, 130, 120, 65, 64, 63, 5, 0];
    use PixelPhase::*;
    let img = classify(12, 1, &grey, levels, 1e-4).unwrap();
    assert_eq!(img.phase, [Aggregate, Aggregate, Aggregate, Aggregate, Mortar, Mortar, Mortar, Mortar, Pore, Pore, Pore, Pore]);
    // Ties: pore before mortar before aggregate.
    let l = Levels { aggregate: 200, mortar: 100, pore: 0 };
    let img = classify(2, 1, &[50, 150], l, 1e-4).unwrap();
    assert_eq!(img.phase, [Pore, Mortar]);
    // Levels need not be ordered.
    let l = Levels { aggregate: 0, mortar: 255, pore: 128 };
    let img = classify(3, 1, &[10, 240, 120], l, 1e-4).unwrap();
    assert_eq!(img.phase, [Aggregate, Mortar, Pore]);
    assert_eq!((img.regions, img.region.clone()), (1, vec![1, 0, 0]));
    // Bad input.
    assert!(classify(2, 2, &[0; 3], levels, 1e-4).is_err());
    assert!(classify(0, 2, &[], levels, 1e-4).is_err());
    assert!(classify(1, 1, &[0], levels, 0.0).is_err());
    assert!(classify(1, 1, &[0], levels, f64::NAN).is_err());
    assert!(classify(1, 1, &[0], Levels { aggregate: 9, mortar: 9, pore: 0 }, 1e-4).is_err());
}

#[test]
fn regions_by_four_connectivity_in_raster_order() {
    let two = picture(&[
        "mmmmmAA", //
        "mAmmmAA", "AAAmmmm", "mmmmmmm",
    ]);
    assert_eq!(two.regions, 2);
    assert_eq!(two.region[5], 1, "the region whose first pixel comes first is 1");
    assert_eq!(two.region[7 + 1], 2);
    assert_eq!(two.region[14], 2);
    assert_eq!(two.region.iter().filter(|&&r| r == 1).count(), 4);
    assert_eq!(two.region.iter().filter(|&&r| r == 2).count(), 4);
    assert!(two.region.iter().zip(&two.phase).all(|(&r, &p)| (r != 0) == (p == PixelPhase::Aggregate)));

    let u = picture(&[
        "AmmmA", //
        "AmmmA", "AAAAA",
    ]);
    assert_eq!(u.regions, 1);
    assert!(u.region.iter().zip(&u.phase).all(|(&r, &p)| r == (p == PixelPhase::Aggregate) as u32));

    // Diagonal contact does not connect; pores and mortar separate alike.
    let diag = picture(&["Am.", "mAm", "..A"]);
    assert_eq!(diag.regions, 3);
    assert_eq!((diag.region[0], diag.region[4], diag.region[8]), (1, 2, 3));
}

#[test]
fn large_serpentine_region_needs_no_recursion() {
    // One aggregate path snaking through 1000 x 1000 pixels (path length ~ 500 000).
    let (w, h) = (1000usize, 1000usize);
    let mut grey = vec![128u8; w * h];
    for row in (0..h).step_by(2) {
        grey[row * w..(row + 1) * w].fill(255);
        if row + 1 < h {
            let col = if (row / 2) % 2 == 0 { w - 1 } else { 0 };
            grey[(row + 1) * w + col] = 255;
        }
    }
    let img = classify(w, h, &grey, Levels::default(), 1e-5).unwrap();
    assert_eq!(img.regions, 1);
    let f = img.fractions();
    assert_eq!(f[2], (500 * 1000 + 500) as f64 / 1e6);
}

#[test]
fn at_maps_corners_with_y_up() {
    // 3 x 2, top-left aggregate, bottom-right pore.
    let img = classify(3, 2, &[255, 128, 128, 128, 128, 0], Levels::default(), 0.5e-3).unwrap();
    assert_eq!(img.extent(), (1.5e-3, 1.0e-3));
    assert_eq!(img.pixel_centre(0, 0), (0.25e-3, 0.75e-3));
    assert_eq!(img.pixel_centre(2, 1), (1.25e-3, 0.25e-3));
    assert_eq!(img.at(0.25e-3, 0.75e-3), Some((PixelPhase::Aggregate, 1)));
    assert_eq!(img.at(1.25e-3, 0.25e-3), Some((PixelPhase::Pore, 0)));
    assert_eq!(img.at(0.0, 0.999e-3), Some((PixelPhase::Aggregate, 1)), "top-left corner");
    assert_eq!(img.at(1.4999e-3, 0.0), Some((PixelPhase::Pore, 0)), "bottom-right corner");
    assert_eq!(img.at(0.25e-3, 0.25e-3), Some((PixelPhase::Mortar, 0)), "bottom-left pixel");
    assert_eq!(img.at(1.5e-3, 0.5e-3), None, "right edge is outside");
    assert_eq!(img.at(0.5e-3, 1.0e-3), None, "top edge is outside");
    assert_eq!(img.at(-1e-9, 0.5e-3), None);
    assert_eq!(img.at(0.5e-3, -1e-9), None);
    assert_eq!(img.at(f64::NAN, 0.5e-3), None);
}

#[test]
fn rasterized_disk_matches_its_area() {
    let (n, ps, r) = (400usize, 0.1e-3, 0.015);
    let c = n as f64 * ps / 2.0;
    let img = LabelImage::rasterize(n, n, ps, |x, y| if (x - c).powi(2) + (y - c).powi(2) < r * r { PixelPhase::Aggregate } else { PixelPhase::Mortar });
    let exact = std::f64::consts::PI * r * r / (n as f64 * ps).powi(2);
    let f = img.fractions();
    assert!((f[2] / exact - 1.0).abs() < 0.01, "{} vs {exact}", f[2]);
    assert_eq!(f[0], 0.0);
    assert!((f.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert_eq!(img.regions, 1);
    // Rasterizing samples pixel centres with y up: an upper half-plane lands in the top rows.
    let half = LabelImage::rasterize(2, 4, 1.0, |_, y| if y > 2.0 { PixelPhase::Pore } else { PixelPhase::Mortar });
    assert_eq!(half.phase[..4], [PixelPhase::Pore; 4]);
    assert_eq!(half.phase[4..], [PixelPhase::Mortar; 4]);
    assert_eq!(LabelImage::rasterize(0, 3, 1.0, specimen).fractions(), [0.0; 3]);
}

#[test]
fn write_read_classify_round_trip_is_exact() {
    let dir = scratch("round-trip");
    let img = LabelImage::rasterize(100, 90, 0.1e-3, specimen);
    assert_eq!(img.regions, 2);
    assert!(img.fractions().iter().all(|&f| f > 0.0));
    for levels in [Levels::default(), Levels { aggregate: 40, mortar: 160, pore: 90 }] {
        let path = dir.join("rt.png");
        img.write_png(&path, levels).unwrap();
        let (w, h, grey) = read_grey(&path).unwrap();
        let back = classify(w, h, &grey, levels, img.pixel_size).unwrap();
        assert_eq!(back.fractions(), img.fractions());
        assert_eq!(back, img);
    }
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn malformed_files_are_errors_naming_the_file() {
    let dir = scratch("bad");
    let err = |name: &str, bytes: &[u8]| -> String {
        let p = dir.join(name);
        fs::write(&p, bytes).unwrap();
        let e = read_grey(&p).unwrap_err();
        assert!(e.contains(name), "error names the file: {e}");
        e
    };
    assert!(err("short.pgm", b"P5\n4 3\n255\n0123456789").contains("truncated"));
    assert!(err("short2.pgm", b"P2\n2 2\n255\n1 2 3\n").contains("truncated"));
    assert!(err("head.pgm", b"P5\n4").contains("truncated"));
    assert!(err("deep.pgm", b"P5\n1 1\n65535\n\0\0").contains("16-bit"));
    assert!(err("over.pgm", b"P2 2 1 100 50 101").contains("exceeds maxval"));
    assert!(err("word.pgm", b"P2 2 x 255 1 2").contains("malformed"));
    assert!(err("zero.pgm", b"P5 0 4 255\n").contains("empty"));
    assert!(err("colour.ppm", b"P6 1 1 255\n\0\0\0").contains("P6"));
    assert!(err("notes.txt", b"just some text\n").contains("not an image"));
    assert!(err("empty.png", b"").contains("empty"));
    // A PNG cut short.
    let good = dir.join("good.png");
    LabelImage::rasterize(30, 30, 1e-4, specimen).write_png(&good, Levels::default()).unwrap();
    let bytes = fs::read(&good).unwrap();
    err("cut.png", &bytes[..bytes.len() / 2]);
    err("header.png", &bytes[..20]);
    // Missing file.
    let e = read_grey(&dir.join("missing.png")).unwrap_err();
    assert!(e.contains("missing.png") && e.contains("cannot read"), "{e}");
    fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn write_png_errors() {
    let dir = scratch("write-err");
    let img = LabelImage::rasterize(3, 3, 1e-4, specimen);
    assert!(img.write_png(&dir.join("no_dir").join("x.png"), Levels::default()).is_err());
    let empty = LabelImage::rasterize(0, 0, 1e-4, specimen);
    assert!(empty.write_png(&dir.join("e.png"), Levels::default()).is_err());
    assert_eq!(fs::read_dir(&dir).unwrap().count(), 0, "nothing left behind");
    fs::remove_dir_all(&dir).unwrap();
}
