//! A small software rasteriser for previews: perspective camera, z-buffer, interpolated vertex
//! normals, hemisphere ambient plus key, fill and rim lights, a shadow map for the key light
//! (on the surface and on an invisible floor under it), supersampled.

use super::canvas::Canvas;
use super::vertex_normals;
use crate::format::UpAxis;
use crate::geometry::{cross, dot, norm, normalize, scale, sub, V3};
use crate::{Error, Mesh, Result};
use rayon::prelude::*;

/// Where the camera looks from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// Degrees around the up axis, 0 looking at the front, positive moving the camera right.
    pub azimuth: f64,
    /// Degrees above the horizontal plane.
    pub elevation: f64,
    /// The world axis that points up: 0, 1, 2 for x, y, z.
    pub up: usize,
    /// Whether up is the negative direction of that axis.
    pub up_negative: bool,
}

impl Default for View {
    fn default() -> Self {
        View {
            azimuth: 35.0,
            elevation: 20.0,
            up: 1,
            up_negative: false,
        }
    }
}

impl View {
    /// Parses `front`, `back`, `left`, `right`, `top`, `bottom`, `iso` or `AZ,EL` in degrees;
    /// the up axis is kept from `self`.
    pub fn with(self, text: &str) -> Result<View> {
        let (az, el) = match text.trim().to_ascii_lowercase().as_str() {
            "front" => (0.0, 0.0),
            "back" => (180.0, 0.0),
            "right" => (90.0, 0.0),
            "left" => (-90.0, 0.0),
            "top" => (0.0, 89.9),
            "bottom" => (0.0, -89.9),
            "iso" => (35.0, 20.0),
            other => {
                let parts: Vec<&str> = other.split(',').map(str::trim).collect();
                let nums: Vec<f64> = parts.iter().filter_map(|p| p.parse().ok()).collect();
                if parts.len() != 2 || nums.len() != 2 || nums.iter().any(|v| !v.is_finite()) {
                    return Err(Error::invalid(format!(
                        "view '{text}': expected front, back, left, right, top, bottom, iso or AZIMUTH,ELEVATION in degrees"
                    )));
                }
                (nums[0], nums[1].clamp(-89.9, 89.9))
            }
        };
        Ok(View {
            azimuth: az,
            elevation: el,
            ..self
        })
    }

    /// Parses an up axis: `x`, `y`, `z`, `-x`, `-y` or `-z` ([`UpAxis::parse`]).
    pub fn with_up(self, text: &str) -> Result<View> {
        Ok(self.with_up_axis(UpAxis::parse(text)?))
    }

    /// This view with `up` pointing up, such as the axis a `.sdv` file records (spec §5).
    pub fn with_up_axis(self, up: UpAxis) -> View {
        let (axis, sign) = up.axis();
        View {
            up: axis,
            up_negative: sign < 0.0,
            ..self
        }
    }

    fn basis(&self) -> (V3, V3, V3) {
        let mut up = [0.0; 3];
        up[self.up.min(2)] = if self.up_negative { -1.0 } else { 1.0 };
        let mut right = [0.0; 3];
        right[if self.up.min(2) == 0 { 1 } else { 0 }] = 1.0;
        let toward = cross(right, up);
        (right, up, toward)
    }
}

/// A perspective camera framed on a set of points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    eye: V3,
    right: V3,
    up: V3,
    forward: V3,
    /// Focal length in pixels, and the screen position of the optical axis.
    focal: f64,
    centre: [f64; 2],
    width: usize,
    height: usize,
    /// The world up direction and the lowest point along it (the floor).
    world_up: V3,
    floor: f64,
    /// Size of the framed points, for biases.
    extent: f64,
}

/// Vertical field of view in degrees before the fit tightens it.
const FOV: f64 = 30.0;

impl Camera {
    /// A camera for `view` whose `width`×`height` picture shows all of `points` with a margin.
    /// Fails when there are no finite points or the size is empty.
    pub fn fit(points: &[[f32; 3]], view: &View, width: usize, height: usize) -> Result<Camera> {
        if width == 0 || height == 0 {
            return Err(Error::invalid("render: picture has no pixels"));
        }
        let pts: Vec<V3> = points
            .iter()
            .map(|p| p.map(f64::from))
            .filter(|p| p.iter().all(|c| c.is_finite()))
            .collect();
        if pts.is_empty() {
            return Err(Error::invalid(
                "render: nothing to frame (no finite vertices)",
            ));
        }
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &pts {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let centre = scale(crate::geometry::add(lo, hi), 0.5);
        let radius = (norm(sub(hi, lo)) / 2.0).max(1e-12);
        let (wr, wu, wt) = view.basis();
        let (az, el) = (view.azimuth.to_radians(), view.elevation.to_radians());
        let dir = normalize(crate::geometry::add(
            scale(
                crate::geometry::add(scale(wt, az.cos()), scale(wr, az.sin())),
                el.cos(),
            ),
            scale(wu, el.sin()),
        ));
        let half = (FOV / 2.0).to_radians();
        let dist = radius / half.sin() * 1.1;
        let eye = crate::geometry::add(centre, scale(dir, dist));
        let forward = scale(dir, -1.0);
        let mut right = cross(forward, wu);
        if norm(right) < 1e-9 {
            right = wr;
        }
        let right = normalize(right);
        let up = cross(right, forward);
        let mut cam = Camera {
            eye,
            right,
            up,
            forward,
            focal: 1.0,
            centre: [0.0, 0.0],
            width,
            height,
            world_up: wu,
            floor: pts
                .iter()
                .map(|p| dot(*p, wu))
                .fold(f64::INFINITY, f64::min),
            extent: radius,
        };
        // Tighten: the points' extent in normalised screen units, centred, filling 90 %.
        let (mut x0, mut x1, mut y0, mut y1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in &pts {
            let q = sub(*p, eye);
            let z = dot(q, forward).max(1e-12);
            let (x, y) = (dot(q, right) / z, dot(q, up) / z);
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let (w, h) = (width as f64, height as f64);
        let sx = (x1 - x0).max(1e-12);
        let sy = (y1 - y0).max(1e-12);
        cam.focal = (0.9 * w / sx).min(0.9 * h / sy);
        cam.centre = [
            w / 2.0 - cam.focal * (x0 + x1) / 2.0,
            h / 2.0 + cam.focal * (y0 + y1) / 2.0,
        ];
        Ok(cam)
    }

    /// The same camera for a picture `k` times larger on each side.
    fn scaled(&self, k: usize) -> Camera {
        let f = k as f64;
        Camera {
            focal: self.focal * f,
            centre: [self.centre[0] * f, self.centre[1] * f],
            width: self.width * k,
            height: self.height * k,
            ..*self
        }
    }

    /// Screen position (pixels, y down) and depth of `p`; depth ≤ 0 is behind the camera.
    fn project(&self, p: V3) -> [f64; 3] {
        let q = sub(p, self.eye);
        let z = dot(q, self.forward);
        let zs = if z.abs() < 1e-12 { 1e-12 } else { z };
        [
            self.centre[0] + self.focal * dot(q, self.right) / zs,
            self.centre[1] - self.focal * dot(q, self.up) / zs,
            z,
        ]
    }

    /// The unit ray direction through screen point `(x, y)`.
    fn ray(&self, x: f64, y: f64) -> V3 {
        let u = (x - self.centre[0]) / self.focal;
        let v = -(y - self.centre[1]) / self.focal;
        normalize(crate::geometry::add(
            self.forward,
            crate::geometry::add(scale(self.right, u), scale(self.up, v)),
        ))
    }
}

/// How a picture is rendered.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    /// Samples per pixel along each side (1 to 4).
    pub supersample: usize,
    /// Surface colour (sRGB).
    pub colour: [u8; 3],
    /// Shadows from the key light, on the surface and on the floor.
    pub shadows: bool,
    /// Ambient occlusion per vertex, from shadow maps in many directions.
    pub occlusion: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            supersample: 3,
            colour: [214, 200, 180],
            shadows: true,
            occlusion: true,
        }
    }
}

/// A rendered picture and how much of it the surface covers.
#[derive(Clone, Debug)]
pub struct Rendered {
    /// The picture.
    pub image: Canvas,
    /// Fraction of the picture's samples that show the surface.
    pub coverage: f64,
}

/// Renders `mesh` as seen by `camera` (see [`Camera::fit`]). An empty mesh gives the
/// background alone.
pub fn render(mesh: &Mesh, camera: &Camera, opts: &RenderOptions) -> Result<Rendered> {
    let ss = opts.supersample.clamp(1, 4);
    super::canvas::check_size(camera.width * ss, camera.height * ss)?;
    if !mesh.triangles.is_empty() {
        mesh.validate("render")?;
    }
    let cam = camera.scaled(ss);
    let (w, h) = (cam.width, cam.height);
    let normals = vertex_normals(mesh);
    let pos: Vec<V3> = mesh.positions.iter().map(|p| p.map(f64::from)).collect();
    let screen: Vec<[f64; 3]> = pos.iter().map(|&p| cam.project(p)).collect();

    // Visibility: nearest triangle and its barycentrics per sample.
    let near = 1e-6 * cam.extent;
    let mut inv_z = vec![0f32; w * h];
    let mut hit = vec![u32::MAX; w * h];
    let mut bary = vec![[0f32; 2]; w * h];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let v = tri.map(|i| screen[i as usize]);
        if v.iter().any(|p| p[2] <= near) {
            continue;
        }
        raster(w, h, [v[0], v[1], v[2]], |x, y, l| {
            let iz = (l[0] / v[0][2] + l[1] / v[1][2] + l[2] / v[2][2]) as f32;
            let k = y * w + x;
            if iz > inv_z[k] {
                inv_z[k] = iz;
                hit[k] = t as u32;
                // Perspective-correct weights.
                let a = l[0] / v[0][2];
                let b = l[1] / v[1][2];
                let s = a + b + l[2] / v[2][2];
                bary[k] = [(a / s) as f32, (b / s) as f32];
            }
        });
    }

    let lights = Lights::new(&cam);
    let shadow = if opts.shadows && !mesh.triangles.is_empty() {
        Some(ShadowMap::new(&pos, &mesh.triangles, lights.key, 1024))
    } else {
        None
    };
    let albedo = opts.colour.map(|c| srgb_to_linear(c as f64));
    let ao = if opts.occlusion && !mesh.triangles.is_empty() {
        occlusion(&pos, &normals, &mesh.triangles)
    } else {
        vec![1.0; pos.len()]
    };

    let mut samples = vec![[0f64; 3]; w * h];
    samples.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, out) in row.iter_mut().enumerate() {
            let k = y * w + x;
            let t = hit[k];
            *out = if t == u32::MAX {
                background(&cam, x as f64 + 0.5, y as f64 + 0.5, shadow.as_ref())
            } else {
                let tri = mesh.triangles[t as usize];
                let [b0, b1] = bary[k].map(f64::from);
                let b2 = 1.0 - b0 - b1;
                let p = [0, 1, 2].map(|a| {
                    b0 * pos[tri[0] as usize][a]
                        + b1 * pos[tri[1] as usize][a]
                        + b2 * pos[tri[2] as usize][a]
                });
                let mut n = [0, 1, 2].map(|a| {
                    b0 * normals[tri[0] as usize][a] as f64
                        + b1 * normals[tri[1] as usize][a] as f64
                        + b2 * normals[tri[2] as usize][a] as f64
                });
                // Two-sided by the triangle's own facing, so that smooth normals turning
                // away near a silhouette are not flipped into the surface.
                let [a, b, c] = tri.map(|i| pos[i as usize]);
                if dot(cross(sub(b, a), sub(c, a)), sub(cam.eye, p)) < 0.0 {
                    n = scale(n, -1.0);
                }
                let occ =
                    b0 * ao[tri[0] as usize] + b1 * ao[tri[1] as usize] + b2 * ao[tri[2] as usize];
                shade(&cam, &lights, shadow.as_ref(), albedo, p, n, occ)
            };
        }
    });

    // Box filter down to the output size.
    let mut image = Canvas::new(camera.width, camera.height, [0; 3])?;
    let mut covered = 0usize;
    for y in 0..camera.height {
        for x in 0..camera.width {
            let mut acc = [0f64; 3];
            for sy in 0..ss {
                for sx in 0..ss {
                    let k = (y * ss + sy) * w + x * ss + sx;
                    covered += usize::from(hit[k] != u32::MAX);
                    for c in 0..3 {
                        acc[c] += samples[k][c];
                    }
                }
            }
            let n = (ss * ss) as f64;
            image.pixels[y * camera.width + x] = acc.map(|v| linear_to_srgb(v / n));
        }
    }
    Ok(Rendered {
        image,
        coverage: covered as f64 / (w * h) as f64,
    })
}

/// Calls `f(x, y, barycentrics)` for every sample centre inside the screen triangle `v`.
fn raster(w: usize, h: usize, v: [[f64; 3]; 3], mut f: impl FnMut(usize, usize, [f64; 3])) {
    let area = edge(v[0], v[1], v[2]);
    if area.is_nan() || area.abs() <= 1e-12 {
        return;
    }
    let x0 = v
        .iter()
        .map(|p| p[0])
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0);
    let x1 = v
        .iter()
        .map(|p| p[0])
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        .min(w as f64 - 1.0);
    let y0 = v
        .iter()
        .map(|p| p[1])
        .fold(f64::INFINITY, f64::min)
        .floor()
        .max(0.0);
    let y1 = v
        .iter()
        .map(|p| p[1])
        .fold(f64::NEG_INFINITY, f64::max)
        .ceil()
        .min(h as f64 - 1.0);
    if !(x0 <= x1 && y0 <= y1) {
        return;
    }
    for y in y0 as usize..=y1 as usize {
        for x in x0 as usize..=x1 as usize {
            let p = [x as f64 + 0.5, y as f64 + 0.5, 0.0];
            let l0 = edge(v[1], v[2], p) / area;
            let l1 = edge(v[2], v[0], p) / area;
            let l2 = 1.0 - l0 - l1;
            if l0 >= 0.0 && l1 >= 0.0 && l2 >= 0.0 {
                f(x, y, [l0, l1, l2]);
            }
        }
    }
}

fn edge(a: [f64; 3], b: [f64; 3], p: [f64; 3]) -> f64 {
    (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])
}

/// Light directions (unit, towards the light) set relative to the camera.
struct Lights {
    key: V3,
    fill: V3,
}

impl Lights {
    fn new(cam: &Camera) -> Lights {
        let back = scale(cam.forward, -1.0);
        let key = normalize(crate::geometry::add(
            crate::geometry::add(scale(cam.world_up, 1.0), scale(cam.right, -0.45)),
            scale(back, 0.35),
        ));
        let fill = normalize(crate::geometry::add(
            crate::geometry::add(scale(cam.world_up, 0.2), scale(cam.right, 0.8)),
            scale(back, 0.4),
        ));
        Lights { key, fill }
    }
}

/// Depth of the surface seen from the key light (orthographic), for shadows.
struct ShadowMap {
    a: V3,
    b: V3,
    dir: V3,
    origin: [f64; 2],
    texel: f64,
    size: usize,
    depth: Vec<f32>,
}

impl ShadowMap {
    fn new(pos: &[V3], tris: &[[u32; 3]], dir: V3, size: usize) -> ShadowMap {
        let mut a = cross(dir, [0.0, 0.0, 1.0]);
        if norm(a) < 0.1 {
            a = cross(dir, [1.0, 0.0, 0.0]);
        }
        let a = normalize(a);
        let b = cross(dir, a);
        let uv: Vec<[f64; 3]> = pos
            .iter()
            .map(|&p| [dot(p, a), dot(p, b), dot(p, dir)])
            .collect();
        let (mut u0, mut u1, mut v0, mut v1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for t in tris {
            for &i in t {
                let p = uv[i as usize];
                u0 = u0.min(p[0]);
                u1 = u1.max(p[0]);
                v0 = v0.min(p[1]);
                v1 = v1.max(p[1]);
            }
        }
        let span = (u1 - u0).max(v1 - v0).max(1e-12) * 1.02;
        let texel = span / size as f64;
        let origin = [u0 - 0.01 * span, v0 - 0.01 * span];
        let mut depth = vec![f32::NEG_INFINITY; size * size];
        for t in tris {
            let v = t.map(|i| {
                let p = uv[i as usize];
                [(p[0] - origin[0]) / texel, (p[1] - origin[1]) / texel, p[2]]
            });
            raster(size, size, v, |x, y, l| {
                let d = (l[0] * v[0][2] + l[1] * v[1][2] + l[2] * v[2][2]) as f32;
                let k = y * size + x;
                if d > depth[k] {
                    depth[k] = d;
                }
            });
        }
        ShadowMap {
            a,
            b,
            dir,
            origin,
            texel,
            size,
            depth,
        }
    }

    /// Fraction of the key light reaching `p` (1 lit, 0 in shadow), 5×5 samples spread by
    /// `spread` texels.
    fn light(&self, p: V3, bias: f64, spread: f64) -> f64 {
        let u = (dot(p, self.a) - self.origin[0]) / self.texel;
        let v = (dot(p, self.b) - self.origin[1]) / self.texel;
        let d = dot(p, self.dir) + bias;
        let mut lit = 0;
        for j in -2..=2 {
            for i in -2..=2 {
                let x = (u + i as f64 * spread).floor();
                let y = (v + j as f64 * spread).floor();
                let inside =
                    x >= 0.0 && y >= 0.0 && (x as usize) < self.size && (y as usize) < self.size;
                if !inside || (self.depth[y as usize * self.size + x as usize] as f64) <= d {
                    lit += 1;
                }
            }
        }
        lit as f64 / 25.0
    }
}

/// Directions of the occlusion shadow maps.
const AO_DIRECTIONS: usize = 32;

/// Per-vertex ambient visibility in [0, 1]: the cosine-weighted share of [`AO_DIRECTIONS`]
/// directions (spread evenly over the sphere) in which a small orthographic shadow map sees
/// the vertex.
fn occlusion(pos: &[V3], normals: &[[f32; 3]], tris: &[[u32; 3]]) -> Vec<f64> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let dirs: Vec<V3> = (0..AO_DIRECTIONS)
        .map(|i| {
            let z = 1.0 - (2.0 * i as f64 + 1.0) / AO_DIRECTIONS as f64;
            let r = (1.0 - z * z).sqrt();
            let a = golden * i as f64;
            [r * a.cos(), r * a.sin(), z]
        })
        .collect();
    let maps: Vec<ShadowMap> = dirs
        .par_iter()
        .map(|&d| ShadowMap::new(pos, tris, d, 384))
        .collect();
    pos.par_iter()
        .zip(normals.par_iter())
        .map(|(&p, n)| {
            let n = n.map(f64::from);
            let (mut seen, mut total) = (0.0, 0.0);
            for m in &maps {
                let w = dot(n, m.dir);
                if w <= 0.0 {
                    continue;
                }
                let off = crate::geometry::add(p, scale(n, m.texel));
                seen += w * m.light(off, m.texel, 0.5);
                total += w;
            }
            if total > 0.0 {
                seen / total
            } else {
                1.0
            }
        })
        .collect()
}

/// Linear-light colour of a surface point with ambient visibility `ao`.
#[allow(clippy::too_many_arguments)]
fn shade(
    cam: &Camera,
    l: &Lights,
    sm: Option<&ShadowMap>,
    albedo: [f64; 3],
    p: V3,
    n: V3,
    ao: f64,
) -> [f64; 3] {
    let n = normalize(n);
    let view = normalize(sub(cam.eye, p));
    let lit = match sm {
        Some(s) => {
            let off = crate::geometry::add(p, scale(n, 1.5 * s.texel));
            s.light(off, 1.5 * s.texel, 0.7)
        }
        None => 1.0,
    };
    let up = 0.5 + 0.5 * dot(n, cam.world_up);
    let sky = [0.50, 0.55, 0.62];
    let ground = [0.22, 0.20, 0.18];
    let nk = dot(n, l.key).max(0.0);
    let nf = dot(n, l.fill).max(0.0);
    let half = normalize(crate::geometry::add(l.key, view));
    let spec = 0.22 * dot(n, half).max(0.0).powf(48.0) * lit;
    let rim = 0.18 * (1.0 - dot(n, view).max(0.0)).powf(3.0);
    let key_c = [1.0, 0.96, 0.90];
    let fill_c = [0.55, 0.62, 0.75];
    [0, 1, 2].map(|c| {
        let amb = 0.7 * ao * (ground[c] + (sky[c] - ground[c]) * up);
        let direct = 0.92 * nk * lit * key_c[c] + 0.35 * ao.sqrt() * nf * fill_c[c];
        albedo[c] * (amb + direct) + (spec + rim) * ao.sqrt()
    })
}

/// Background gradient, darkened where the floor under the object is in shadow.
fn background(cam: &Camera, x: f64, y: f64, sm: Option<&ShadowMap>) -> [f64; 3] {
    let t = y / cam.height as f64;
    let top = [0.86, 0.88, 0.91];
    let bottom = [0.62, 0.65, 0.70];
    let mut c = [0, 1, 2].map(|k| top[k] + (bottom[k] - top[k]) * t);
    if let Some(s) = sm {
        let d = cam.ray(x, y);
        let du = dot(d, cam.world_up);
        let height = dot(cam.eye, cam.world_up) - cam.floor;
        if du < -1e-9 && height > 0.0 {
            let p = crate::geometry::add(cam.eye, scale(d, height / -du));
            let lit = s.light(p, 2.0 * s.texel, 2.5);
            let k = 1.0 - 0.45 * (1.0 - lit);
            c = c.map(|v| v * k);
        }
    }
    c
}

fn srgb_to_linear(c: f64) -> f64 {
    let c = c / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn linear_to_srgb(v: f64) -> u8 {
    let v = v.clamp(0.0, 1.0);
    let s = if v <= 0.0031308 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0).round() as u8
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Grid, Volume};

    fn sphere_mesh() -> Mesh {
        let grid = Grid {
            origin: [-1.5; 3],
            h: 0.1,
            dims: [31; 3],
        };
        let mut v = Volume::filled(grid, 0.0f32);
        for k in 0..31 {
            for j in 0..31 {
                for i in 0..31 {
                    let p = grid.position(i, j, k);
                    v.set(i, j, k, (norm(p) - 1.0) as f32);
                }
            }
        }
        crate::surface::extract_mesh(&v)
    }

    fn luminance(c: [u8; 3]) -> f64 {
        (c[0] as f64 + c[1] as f64 + c[2] as f64) / 3.0
    }

    #[test]
    fn sphere_render_statistics() {
        let m = sphere_mesh();
        let cam = Camera::fit(&m.positions, &View::default(), 96, 72).unwrap();
        let r = render(&m, &cam, &RenderOptions::default()).unwrap();
        assert_eq!((r.image.width, r.image.height), (96, 72));
        // The sphere fills 90 % of the height: a disc of diameter ~65 px in 96 × 72.
        let expected = std::f64::consts::PI * (0.45f64 * 72.0).powi(2) / (96.0 * 72.0);
        assert!(
            (r.coverage - expected).abs() < 0.05,
            "coverage {} vs {expected}",
            r.coverage
        );
        let mean: f64 =
            r.image.pixels.iter().map(|&c| luminance(c)).sum::<f64>() / r.image.pixels.len() as f64;
        assert!((90.0..230.0).contains(&mean), "mean brightness {mean}");
        // Key light from the upper left: the upper-left of the disc is brighter than the
        // lower right.
        let ul = luminance(r.image.get(36, 22));
        let lr = luminance(r.image.get(60, 52));
        assert!(ul > lr + 20.0, "upper left {ul}, lower right {lr}");
        // Background in the corner.
        assert!(luminance(r.image.get(1, 1)) > 180.0);
    }

    #[test]
    fn empty_mesh_is_background_and_views_parse() {
        let m = sphere_mesh();
        let cam = Camera::fit(&m.positions, &View::default(), 32, 24).unwrap();
        let r = render(&Mesh::default(), &cam, &RenderOptions::default()).unwrap();
        assert_eq!(r.coverage, 0.0);
        let v = View::default()
            .with("front")
            .unwrap()
            .with_up("-z")
            .unwrap();
        assert_eq!(
            (v.azimuth, v.elevation, v.up, v.up_negative),
            (0.0, 0.0, 2, true)
        );
        assert_eq!(View::default().with("10, 30").unwrap().elevation, 30.0);
        assert!(View::default().with("sideways").is_err());
        assert!(View::default().with_up("w").is_err());
        assert!(Camera::fit(&[], &View::default(), 10, 10).is_err());
        assert!(Camera::fit(&m.positions, &View::default(), 0, 10).is_err());
    }
}
