//! A small animated-GIF writer for rendered RGB frames.
//!
//! Each frame after the first is written as the bounding box of the pixels that changed,
//! with unchanged pixels transparent (so static parts — axes, grid, goals — cost nothing),
//! and with its own 255-colour palette: the figure's known colours first (kept exact), then
//! the most frequent colours of the changed pixels (5 bits per channel), every other colour
//! mapped to the nearest palette entry.

use std::io::Write;

const TRANSPARENT: u8 = 255;
const BINS: usize = 1 << 15;

fn bin(r: u8, g: u8, b: u8) -> usize {
    ((r as usize >> 3) << 10) | ((g as usize >> 3) << 5) | (b as usize >> 3)
}

fn dist2(a: [u8; 3], b: [i32; 3]) -> i32 {
    let d = [a[0] as i32 - b[0], a[1] as i32 - b[1], a[2] as i32 - b[2]];
    // Weighted towards green, as the eye is.
    2 * d[0] * d[0] + 4 * d[1] * d[1] + 3 * d[2] * d[2]
}

pub(crate) struct GifWriter<W: Write> {
    encoder: gif::Encoder<W>,
    width: usize,
    height: usize,
    delay_cs: u16,
    keys: Vec<[u8; 3]>,
    prev: Option<Vec<u8>>,
    frames: usize,
}

impl<W: Write> GifWriter<W> {
    /// `keys`: colours to keep exact (at most 64 are used).
    pub fn new(
        out: W,
        width: u16,
        height: u16,
        delay_cs: u16,
        keys: &[[u8; 3]],
    ) -> Result<Self, gif::EncodingError> {
        let mut encoder = gif::Encoder::new(out, width, height, &[])?;
        encoder.set_repeat(gif::Repeat::Infinite)?;
        let mut k: Vec<[u8; 3]> = Vec::new();
        for c in keys {
            if !k.contains(c) && k.len() < 64 {
                k.push(*c);
            }
        }
        Ok(GifWriter {
            encoder,
            width: width as usize,
            height: height as usize,
            delay_cs,
            keys: k,
            prev: None,
            frames: 0,
        })
    }

    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Adds a frame: `rgb` is `width·height` pixels, 3 bytes each, row-major.
    pub fn push(&mut self, rgb: &[u8]) -> Result<(), gif::EncodingError> {
        let (w, h) = (self.width, self.height);
        assert_eq!(rgb.len(), w * h * 3, "frame buffer of the wrong size");
        let changed = |i: usize| match &self.prev {
            None => true,
            Some(p) => p[3 * i..3 * i + 3] != rgb[3 * i..3 * i + 3],
        };
        // Bounding box of the changed pixels.
        let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0usize, 0usize);
        for y in 0..h {
            for x in 0..w {
                if changed(y * w + x) {
                    x0 = x0.min(x);
                    x1 = x1.max(x);
                    y0 = y0.min(y);
                    y1 = y1.max(y);
                }
            }
        }
        let mut frame = gif::Frame {
            delay: self.delay_cs,
            dispose: gif::DisposalMethod::Keep,
            transparent: Some(TRANSPARENT),
            ..gif::Frame::default()
        };
        if x0 > x1 {
            // Nothing changed: one transparent pixel keeps the frame (and its delay).
            frame.width = 1;
            frame.height = 1;
            frame.palette = Some(vec![0; 256 * 3]);
            frame.buffer = vec![TRANSPARENT].into();
        } else {
            let (bw, bh) = (x1 - x0 + 1, y1 - y0 + 1);
            // Histogram of the changed pixels.
            let mut count = vec![0u32; BINS];
            let mut sum = vec![[0u64; 3]; BINS];
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let i = y * w + x;
                    if changed(i) {
                        let p = &rgb[3 * i..3 * i + 3];
                        let b = bin(p[0], p[1], p[2]);
                        count[b] += 1;
                        for c in 0..3 {
                            sum[b][c] += p[c] as u64;
                        }
                    }
                }
            }
            let mean = |b: usize| -> [i32; 3] {
                let n = count[b].max(1) as u64;
                [
                    (sum[b][0] / n) as i32,
                    (sum[b][1] / n) as i32,
                    (sum[b][2] / n) as i32,
                ]
            };
            let mut palette: Vec<[u8; 3]> = self.keys.clone();
            let mut exact: Vec<Option<([u8; 3], u8)>> = vec![None; BINS];
            for (j, k) in self.keys.iter().enumerate() {
                exact[bin(k[0], k[1], k[2])] = Some((*k, j as u8));
            }
            let mut popular: Vec<usize> = (0..BINS).filter(|&b| count[b] > 0).collect();
            popular.sort_by(|&a, &b| count[b].cmp(&count[a]).then(a.cmp(&b)));
            for &b in &popular {
                if palette.len() >= 255 {
                    break;
                }
                let m = mean(b);
                if palette.iter().all(|p| dist2(*p, m) > 24) {
                    palette.push([m[0] as u8, m[1] as u8, m[2] as u8]);
                }
            }
            // Nearest palette entry of every present bin.
            let mut lut = vec![0u8; BINS];
            for &b in &popular {
                let m = mean(b);
                let mut best = (i32::MAX, 0usize);
                for (j, p) in palette.iter().enumerate() {
                    let d = dist2(*p, m);
                    if d < best.0 {
                        best = (d, j);
                    }
                }
                lut[b] = best.1 as u8;
            }
            let mut buffer = Vec::with_capacity(bw * bh);
            for y in y0..=y1 {
                for x in x0..=x1 {
                    let i = y * w + x;
                    if !changed(i) {
                        buffer.push(TRANSPARENT);
                        continue;
                    }
                    let p = [rgb[3 * i], rgb[3 * i + 1], rgb[3 * i + 2]];
                    let b = bin(p[0], p[1], p[2]);
                    buffer.push(match exact[b] {
                        Some((k, j)) if k == p => j,
                        _ => lut[b],
                    });
                }
            }
            let mut flat: Vec<u8> = palette.iter().flatten().copied().collect();
            flat.resize(256 * 3, 0);
            frame.left = x0 as u16;
            frame.top = y0 as u16;
            frame.width = bw as u16;
            frame.height = bh as u16;
            frame.palette = Some(flat);
            frame.buffer = buffer.into();
        }
        self.encoder.write_frame(&frame)?;
        match &mut self.prev {
            Some(p) => p.copy_from_slice(rgb),
            None => self.prev = Some(rgb.to_vec()),
        }
        self.frames += 1;
        Ok(())
    }

    pub fn finish(self) -> Result<W, gif::EncodingError> {
        self.encoder.into_inner()
    }
}
