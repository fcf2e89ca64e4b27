//! Decoding a `.sdv` file as its bytes arrive (a download, a viewer redrawing as it goes).
//!
//! A [`StreamDecoder`] is fed the file's bytes in order with [`StreamDecoder::push`], in pieces
//! of any size. It stores them once; until the header is complete it says how many bytes the
//! header takes at least ([`Status::NeedMore`]), and from then on any decode is possible
//! ([`Status::Ready`]). A decode of the bytes present gives what [`Decoder::open`] of that
//! prefix and [`Decoder::decode`] give, bit for bit, and every error is the one `open` gives
//! for the same prefix (a push that fails leaves the decoder as it was).
//!
//! ```no_run
//! use libsdv::{Budget, Status, StreamDecoder};
//! # fn main() -> libsdv::Result<()> {
//! let file = std::fs::read("horse.sdv").unwrap();
//! let mut dec = StreamDecoder::new();
//! for piece in file.chunks(1024) {
//!     if let Status::Ready = dec.push(piece)? {
//!         let decoded = dec.decode(Budget::All, 0)?;
//!         println!("{} bytes: {} samples", dec.len(), decoded.volume.data.len());
//!     }
//! }
//! # Ok(())
//! # }
//! ```

use crate::codec::{self, Budget, Decoded, Decoder, Limits, Reconstruction};
use crate::coder;
use crate::format::{self, Header, PassEntry, SubbandEntry, UpAxis};
use crate::progress::{Progress, Stage};
use crate::wavelet::Layout;
use crate::{Error, Grid, Result, Volume};

/// Where a stream stands after a push.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// The header is not complete: the file is at least `at_least` bytes before its payload
    /// ([`header_bound`]), exactly that once the length and tag of the last chunk before DATA
    /// are in.
    NeedMore {
        /// The least total length the header can have, given the bytes present.
        at_least: usize,
    },
    /// The header is in: decodes are possible (of whatever payload is present).
    Ready,
}

/// Decoding a `.sdv` file as its bytes arrive (a download, a viewer redrawing as it goes).
///
/// A [`StreamDecoder`] is fed the file's bytes in order with [`StreamDecoder::push`], in pieces
/// of any size. It stores them once; until the header is complete it says how many bytes the
/// header takes at least ([`Status::NeedMore`]), and from then on any decode is possible
/// ([`Status::Ready`]). A decode of the bytes present gives what [`Decoder::open`] of that
/// prefix and [`Decoder::decode`] give, bit for bit, and every error is the one `open` gives
/// for the same prefix (a push that fails leaves the decoder as it was).
///
/// ```no_run
/// use libsdv::{Budget, Status, StreamDecoder};
/// # fn main() -> libsdv::Result<()> {
/// let file = std::fs::read("horse.sdv").unwrap();
/// let mut dec = StreamDecoder::new();
/// for piece in file.chunks(1024) {
///     if let Status::Ready = dec.push(piece)? {
///         let decoded = dec.decode(Budget::All, 0)?;
///         println!("{} bytes: {} samples", dec.len(), decoded.volume.data.len());
///     }
/// }
/// # Ok(())
/// # }
/// ```
///
pub struct StreamDecoder {
    /// Every byte pushed, in order: the only copy.
    bytes: Vec<u8>,
    limits: Limits,
    /// The file's header (a decoder with no payload of its own), once it is complete.
    head: Option<Decoder>,
    /// True once the whole file is present and its payload checksum verified.
    whole: bool,
    /// The coder's state after the last decode of everything present, resumed by the next
    /// ([`coder::Resumable`]): each decision is decoded once however often the caller decodes.
    coder: Option<coder::Resumable>,
    /// A buffer handed back by [`StreamDecoder::recycle`], which the next resumed decode
    /// reconstructs its coefficients into (no fresh pages at every decode).
    spare: Vec<i32>,
}

impl std::fmt::Debug for StreamDecoder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StreamDecoder")
            .field("bytes", &self.bytes.len())
            .field("limits", &self.limits)
            .field("header", &self.head.as_ref().map(|d| d.header()))
            .field("complete", &self.whole)
            .field("memory", &self.memory())
            .finish()
    }
}

impl Default for StreamDecoder {
    fn default() -> Self {
        StreamDecoder::new()
    }
}

impl StreamDecoder {
    /// A decoder with no bytes yet, within the default [`Limits`].
    pub fn new() -> StreamDecoder {
        StreamDecoder::with_limits(Limits::default())
    }

    /// A decoder with no bytes yet, within `limits`: a header whose grid exceeds them is
    /// refused by [`StreamDecoder::push`] before anything is allocated for it.
    pub fn with_limits(limits: Limits) -> StreamDecoder {
        StreamDecoder {
            bytes: Vec::new(),
            limits,
            head: None,
            whole: false,
            coder: None,
            spare: Vec::new(),
        }
    }

    /// Replaces the limits: later pushes and decodes are held to them.
    pub fn set_limits(&mut self, limits: Limits) {
        self.limits = limits;
    }

    /// The limits pushes and decodes are held to.
    pub fn limits(&self) -> &Limits {
        &self.limits
    }

    /// Reserves room for `additional` more bytes, so that a caller can tell a failed
    /// allocation apart from a bad file before pushing.
    pub fn try_reserve(
        &mut self,
        additional: usize,
    ) -> std::result::Result<(), std::collections::TryReserveError> {
        self.bytes.try_reserve(additional)
    }

    /// Appends the next bytes of the file. `NeedMore` while the header is incomplete, `Ready`
    /// from then on; an error is what [`Decoder::open`] says of the bytes present with these
    /// (a corrupt header, a grid beyond the limits, a payload whose checksum fails, bytes
    /// past the file's end), and then the decoder is as it was before the call.
    pub fn push(&mut self, data: &[u8]) -> Result<Status> {
        let old = self.bytes.len();
        self.bytes.try_reserve(data.len()).map_err(|_| {
            Error::TooLarge(format!(
                "cannot grow the stream's buffer to {} bytes",
                old.saturating_add(data.len())
            ))
        })?;
        self.bytes.extend_from_slice(data);
        match self.take_in() {
            Ok(s) => Ok(s),
            Err(e) => {
                self.bytes.truncate(old);
                Err(e)
            }
        }
    }

    /// Reads what the bytes present add: the header once it completes, the payload's
    /// checksum once the file's last byte is in. The payload between is not looked at (it
    /// cannot be wrong until it is whole, spec §8.1).
    fn take_in(&mut self) -> Result<Status> {
        let have = self.bytes.len();
        match &self.head {
            None => match format::read(&self.bytes) {
                Ok(read) => {
                    let whole = !read.truncated;
                    let (head, _payload) = Decoder::from_read(read, &self.limits)?.into_parts();
                    self.head = Some(head);
                    self.whole = whole;
                    Ok(Status::Ready)
                }
                Err(Error::Truncated { .. }) => Ok(Status::NeedMore {
                    at_least: header_bound(&self.bytes),
                }),
                Err(e) => Err(e),
            },
            Some(head) => {
                if have >= file_len(head) && (have != file_len(head) || !self.whole) {
                    // The end is in (or passed): check as `Decoder::open` would.
                    let read = format::read(&self.bytes)?;
                    self.whole = !read.truncated;
                }
                Ok(Status::Ready)
            }
        }
    }

    /// Where the stream stands: as the last push said.
    pub fn status(&self) -> Status {
        match self.head {
            Some(_) => Status::Ready,
            None => Status::NeedMore {
                at_least: header_bound(&self.bytes),
            },
        }
    }

    /// Bytes received.
    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    /// True before any byte has arrived.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// The bytes received, in order.
    pub fn bytes(&self) -> &[u8] {
        &self.bytes
    }

    /// The least the header can be ([`header_bound`] of the bytes present), and exactly the
    /// header's length (the file offset of the payload) once it is in.
    pub fn header_bound(&self) -> usize {
        match &self.head {
            Some(h) => h.payload_offset(),
            None => header_bound(&self.bytes),
        }
    }

    /// True once every byte of the file is present and its checksum verified.
    pub fn complete(&self) -> bool {
        self.whole
    }

    /// Bytes this decoder holds: the file so far (its buffer's capacity) and any decoder
    /// state kept between decodes.
    pub fn memory(&self) -> usize {
        self.bytes.capacity()
            + self.coder.as_ref().map_or(0, |c| c.memory())
            + 4 * self.spare.capacity()
    }

    /// Hands back a decoded volume that the caller no longer needs (a viewer that has
    /// extracted its surface): its memory holds the next decode's coefficients, so that a
    /// decode at every redraw writes memory it wrote before instead of taking fresh pages (a
    /// page fault per 2 MiB or 4 KiB on first touch). The next decode's result is the same
    /// either way; until then, [`StreamDecoder::memory`] counts the buffer.
    pub fn recycle(&mut self, volume: Volume<f32>) {
        let data = volume.data;
        if data.capacity() > self.spare.capacity() {
            // f32 to i32 of the same size: collected in place, the allocation kept.
            self.spare = data.into_iter().map(|_| 0i32).collect();
        }
    }

    /// The header, once it is in.
    pub fn header(&self) -> Option<&Header> {
        self.head.as_ref().map(|d| d.header())
    }

    /// What the header says, once it is in: the file's [`StreamInfo`].
    pub fn info(&self) -> Option<StreamInfo<'_>> {
        let head = self.head.as_ref()?;
        Some(StreamInfo {
            head,
            present: self.payload_present(head),
            whole: self.whole,
        })
    }

    /// Payload bytes present.
    fn payload_present(&self, head: &Decoder) -> usize {
        (self.bytes.len() - head.payload_offset()).min(head.payload_total())
    }

    /// The error a decode before the header is complete gives: `Decoder::open`'s for the
    /// bytes present (a [`Error::Truncated`]).
    fn not_ready(&self) -> Error {
        match format::read(&self.bytes) {
            Err(e) => e,
            Ok(_) => Error::invalid("the stream's header was refused"),
        }
    }

    /// Decodes `budget` of the bytes present at resolution `level`, as
    /// [`Decoder::decode`] of [`Decoder::open`] of those bytes does.
    pub fn decode(&mut self, budget: Budget, level: usize) -> Result<Decoded> {
        self.decode_with(budget, level, Reconstruction::Estimated, Progress::NONE)
    }

    /// [`StreamDecoder::decode`] with the reconstruction chosen and reporting to `progress`
    /// (the coefficients, then the inverse transform), which can cancel it.
    pub fn decode_with(
        &mut self,
        budget: Budget,
        level: usize,
        rec: Reconstruction,
        progress: Progress<'_>,
    ) -> Result<Decoded> {
        let Some(head) = &self.head else {
            return Err(self.not_ready());
        };
        head.check_level(level)?;
        codec::check_limits(head.header(), &self.limits)?;
        progress.report(Stage::Decoding, 0.0)?;
        let d = self.coefficients(budget, progress.part(0.0, codec::COEFFICIENT_SHARE))?;
        let head = self.head.as_ref().expect("checked above");
        head.reconstruct(d, self.whole, level, rec, progress)
    }

    /// The wavelet coefficients `budget` of the bytes present decodes to, as
    /// [`Decoder::decode_coefficients`] gives them.
    pub fn decode_coefficients(&mut self, budget: Budget) -> Result<coder::Decoded> {
        if self.head.is_none() {
            return Err(self.not_ready());
        }
        self.coefficients(budget, Progress::NONE)
    }

    /// The coefficients of `budget`: a budget that takes everything present resumes the coder
    /// where the last such decode stopped; a smaller one (fewer bytes or passes) decodes its
    /// prefix from the start, as [`Decoder`] does, and leaves the resumed state alone.
    fn coefficients(&mut self, budget: Budget, progress: Progress<'_>) -> Result<coder::Decoded> {
        let head = self.head.as_ref().expect("header checked by the caller");
        let off = head.payload_offset();
        let payload = &self.bytes[off..off + self.payload_present(head)];
        let (prefix, max_passes) = head.budget_prefix(budget, payload.len())?;
        let all = coder::pass_count(head.header().top_plane);
        if prefix < payload.len() || max_passes.is_some_and(|k| k < all) {
            return head.coefficients_of(&payload[..prefix], max_passes, progress);
        }
        let (weights, ends, scale, entropy) = head.coder_params()?;
        let c = match &mut self.coder {
            Some(c) => c,
            None => self.coder.insert(coder::Resumable::new(
                head.layout(),
                head.header().top_plane,
                &weights,
                scale,
                entropy,
            )?),
        };
        c.advance(payload, &ends, progress)?;
        Ok(c.decoded_in(std::mem::take(&mut self.spare)))
    }
}

/// The file size a header declares (signature to DATA's CRC).
fn file_len(head: &Decoder) -> usize {
    head.payload_offset() + head.payload_total() + 4
}

/// What a stream's header says and how much of the payload is present.
#[derive(Clone, Copy, Debug)]
pub struct StreamInfo<'a> {
    head: &'a Decoder,
    present: usize,
    whole: bool,
}

impl<'a> StreamInfo<'a> {
    /// The header chunk.
    pub fn header(&self) -> &'a Header {
        self.head.header()
    }
    /// The up axis the file records, `None` when it records none.
    pub fn up(&self) -> Option<UpAxis> {
        self.head.up()
    }
    /// The level set that is the file's surface on a decoded grid of cell `h`
    /// ([`Decoder::surface_iso`]).
    pub fn surface_iso(&self, h: f64) -> f32 {
        self.head.surface_iso(h)
    }
    /// The subband layout.
    pub fn layout(&self) -> &'a Layout {
        self.head.layout()
    }
    /// The pass index.
    pub fn passes(&self) -> &'a [PassEntry] {
        self.head.passes()
    }
    /// Passes whose bytes are all present.
    pub fn passes_present(&self) -> usize {
        self.passes()
            .iter()
            .filter(|p| p.end as usize <= self.present)
            .count()
    }
    /// The subband table.
    pub fn subbands(&self) -> &'a [SubbandEntry] {
        self.head.subbands()
    }
    /// The `meta` text, if any.
    pub fn meta(&self) -> Option<&'a str> {
        self.head.meta()
    }
    /// File offset of the first payload byte (the header's length).
    pub fn payload_offset(&self) -> usize {
        self.head.payload_offset()
    }
    /// Payload bytes present.
    pub fn payload_present(&self) -> usize {
        self.present
    }
    /// The payload length the file declares.
    pub fn payload_total(&self) -> usize {
        self.head.payload_total()
    }
    /// The whole file's size, as its header declares it.
    pub fn file_len(&self) -> usize {
        file_len(self.head)
    }
    /// True once every byte of the file is present and its checksum verified.
    pub fn complete(&self) -> bool {
        self.whole
    }
    /// Levels a decode may ask for: 0 to this.
    pub fn levels(&self) -> usize {
        self.head.levels()
    }
    /// The full-resolution grid.
    pub fn grid(&self) -> Grid {
        self.head.grid()
    }
}

/// A lower bound on the header length of the file `bytes` begins (spec/SDV.md §4, §8.1), from
/// the chunk lengths present: each chunk whose length is in counts in full, each required
/// chunk not yet seen at its smallest, and DATA's length and tag last. It is the exact length
/// once the length and tag of the last chunk before DATA are in.
pub fn header_bound(bytes: &[u8]) -> usize {
    const SIGNATURE: usize = 8;
    const FRAMING: usize = 12;
    const HEAD_LEN: usize = 64;
    let u32_at = |at: usize| -> Option<usize> {
        let b = bytes.get(at..at + 4)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let (mut head, mut band, mut pass) = (false, false, false);
    let mut steps = 0usize;
    // The smallest the required chunks not seen yet can be, then DATA's length and tag.
    let rest = |head: bool, band: bool, pass: bool, steps: usize| {
        let mut n = FRAMING - 4;
        if !head {
            n += FRAMING + HEAD_LEN;
        }
        if !band {
            n += FRAMING + steps + 1;
        }
        if !pass {
            n += FRAMING;
        }
        n
    };
    let mut pos = SIGNATURE;
    loop {
        let (Some(len), Some(tag)) = (u32_at(pos), bytes.get(pos + 4..pos + 8)) else {
            return pos + rest(head, band, pass, steps);
        };
        match tag {
            b"DATA" => return pos + FRAMING - 4,
            b"HEAD" => {
                head = true;
                steps = bytes.get(pos + 8 + 56).map_or(0, |&s| s as usize);
            }
            b"BAND" => band = true,
            b"PASS" => pass = true,
            _ => {}
        }
        let end = pos.saturating_add(FRAMING).saturating_add(len);
        if end > bytes.len() {
            return end.saturating_add(rest(head, band, pass, steps));
        }
        pos = end;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::codec::{encode_mesh, EncodeOptions};
    use crate::volume::Sizing;
    use crate::Mesh;

    fn same(a: &Decoded, b: &Decoded, what: &str) {
        assert_eq!(a.volume.grid, b.volume.grid, "{what}: grid");
        let (x, y): (Vec<u32>, Vec<u32>) = (
            a.volume.data.iter().map(|v| v.to_bits()).collect(),
            b.volume.data.iter().map(|v| v.to_bits()).collect(),
        );
        assert!(x == y, "{what}: samples differ");
        assert_eq!(a.bytes_used, b.bytes_used, "{what}: bytes_used");
        assert_eq!(a.passes_complete, b.passes_complete, "{what}: passes");
        assert_eq!(a.complete, b.complete, "{what}: complete");
    }

    /// Pushes `file` in pieces of the sizes `pieces` cycles through; after every piece, the
    /// stream says and decodes what `Decoder::open` of the same prefix does (decoding after
    /// every `every`-th piece and at the end).
    fn check_pieces(file: &[u8], pieces: &[usize], every: usize, name: &str) {
        let mut s = StreamDecoder::new();
        let (mut at, mut k) = (0, 0);
        while at < file.len() {
            let n = pieces[k % pieces.len()].min(file.len() - at);
            let prefix = &file[..at + n];
            let what = format!("{name}, {} bytes", prefix.len());
            let got = s.push(&file[at..at + n]);
            match Decoder::open(prefix) {
                Err(Error::Truncated { .. }) => {
                    assert_eq!(
                        got.unwrap(),
                        Status::NeedMore {
                            at_least: header_bound(prefix)
                        },
                        "{what}"
                    );
                    let e = s.decode(Budget::All, 0).unwrap_err();
                    assert!(matches!(e, Error::Truncated { .. }), "{what}: {e}");
                    assert_eq!(
                        e.to_string(),
                        Decoder::open(prefix).unwrap_err().to_string()
                    );
                }
                Err(e) => {
                    let g = got.expect_err(&what);
                    assert_eq!(g.to_string(), e.to_string(), "{what}");
                    assert_eq!(s.len(), at, "{what}: a failed push changes nothing");
                    return;
                }
                Ok(d) => {
                    assert_eq!(got.unwrap(), Status::Ready, "{what}");
                    assert_eq!(s.status(), Status::Ready);
                    assert_eq!(s.complete(), !d.truncated(), "{what}");
                    let info = s.info().unwrap();
                    assert_eq!(info.payload_present(), d.payload_present(), "{what}");
                    assert_eq!(s.header_bound(), d.payload_offset(), "{what}");
                    let last = at + n == file.len();
                    if k % every == 0 || last {
                        let levels = d.levels();
                        let present = d.payload_offset() + d.payload_present();
                        let mut budgets = vec![
                            Budget::All,
                            Budget::Passes(1),
                            Budget::Passes(d.passes().len()),
                            Budget::Bytes(d.payload_offset()),
                            Budget::Bytes(present),
                            Budget::Bytes(present / 2),
                        ];
                        if d.payload_offset() > 0 {
                            budgets.push(Budget::Bytes(d.payload_offset() - 1));
                        }
                        for b in budgets {
                            for level in [0, levels] {
                                let w = format!("{what}, {b:?}, level {level}");
                                match (d.decode(b, level), s.decode(b, level)) {
                                    (Ok(x), Ok(y)) => same(&x, &y, &w),
                                    (Err(x), Err(y)) => {
                                        assert_eq!(x.to_string(), y.to_string(), "{w}")
                                    }
                                    (x, y) => panic!("{w}: {:?} vs {:?}", x.is_ok(), y.is_ok()),
                                }
                            }
                        }
                        let rec = Reconstruction::Midpoint;
                        let x = d.decode_with(Budget::All, 0, rec).unwrap();
                        let y = s.decode_with(Budget::All, 0, rec, Progress::NONE).unwrap();
                        same(&x, &y, &format!("{what}, midpoint"));
                        assert_eq!(
                            d.decode_coefficients(Budget::All).unwrap(),
                            s.decode_coefficients(Budget::All).unwrap(),
                            "{what}: coefficients"
                        );
                    }
                }
            }
            at += n;
            k += 1;
        }
        // Past the end: the error `open` gives, and nothing changes.
        if Decoder::open(file).is_ok_and(|d| !d.truncated()) {
            let mut longer = file.to_vec();
            longer.push(0);
            let e = Decoder::open(&longer).unwrap_err().to_string();
            assert_eq!(s.push(&[0]).unwrap_err().to_string(), e);
            assert_eq!(s.len(), file.len());
            assert!(s.complete());
        }
    }

    fn conformance() -> Vec<(String, Vec<u8>)> {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("spec/conformance");
        let mut files: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "sdv"))
            .collect();
        files.sort();
        assert!(files.len() > 40, "conformance vectors in {}", dir.display());
        files
            .into_iter()
            .map(|p| {
                let name = p.file_name().unwrap().to_string_lossy().into_owned();
                (name, std::fs::read(&p).unwrap())
            })
            .collect()
    }

    #[test]
    fn conformance_vectors_stream_as_they_open() {
        for (name, file) in conformance() {
            check_pieces(&file, &[1], 29, &name);
            check_pieces(&file, &[7, 13, 1, 64], 3, &name);
            check_pieces(&file, &[file.len()], 1, &name);
        }
    }

    fn tetrahedron() -> Mesh {
        Mesh {
            positions: vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 0.0, 1.0],
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn a_mesh_streams_as_it_opens() {
        let path =
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/bunny_npm.ply");
        let mesh = crate::mesh::read(&path).unwrap();
        let opts = EncodeOptions {
            sizing: Sizing::Resolution(40),
            ..EncodeOptions::default()
        };
        let (file, _) = encode_mesh(&mesh, &opts).unwrap();
        check_pieces(&file, &[1], 211, "bunny 40");
        check_pieces(&file, &[1000, 1, 333], 1, "bunny 40");
        check_pieces(&file, &[file.len()], 1, "bunny 40");
    }

    #[test]
    fn recycled_volumes_change_no_decode() {
        let opts = EncodeOptions {
            sizing: Sizing::Resolution(24),
            ..EncodeOptions::default()
        };
        let (file, _) = encode_mesh(&tetrahedron(), &opts).unwrap();
        let mut plain = StreamDecoder::new();
        let mut recycling = StreamDecoder::new();
        for piece in file.chunks(97) {
            plain.push(piece).unwrap();
            if recycling.push(piece).unwrap() != Status::Ready {
                continue;
            }
            let want = plain.decode(Budget::All, 0).unwrap();
            let got = recycling.decode(Budget::All, 0).unwrap();
            same(&want, &got, &format!("{} bytes", recycling.len()));
            // Full-size, then smaller (a coarser level's) and foreign (any values) buffers.
            recycling.recycle(got.volume);
            let coarse = recycling.decode(Budget::All, 1).unwrap();
            same(&plain.decode(Budget::All, 1).unwrap(), &coarse, "level 1");
            recycling.recycle(coarse.volume);
            let mut noise = want.volume.clone();
            noise.data.iter_mut().for_each(|v| *v = f32::NAN);
            recycling.recycle(noise);
        }
        assert!(recycling.complete());
        assert!(recycling.memory() > plain.memory());
    }

    #[test]
    fn header_bounds_grow_to_the_header_length() {
        let opts = EncodeOptions {
            sizing: Sizing::Resolution(16),
            ..EncodeOptions::default()
        };
        let (file, _) = encode_mesh(&tetrahedron(), &opts).unwrap();
        let header = Decoder::open(&file).unwrap().payload_offset();
        // The meta chunk is the last before DATA: its length and tag fix the header's.
        let meta = file.windows(4).position(|w| w == b"meta").unwrap() - 4;
        let mut last = 0;
        for n in 0..=header {
            let b = header_bound(&file[..n]);
            assert!(b >= last && b <= header, "prefix {n}: {b} of {header}");
            assert!(b > n || n == header, "prefix {n}: {b}");
            if n >= meta + 8 {
                assert_eq!(b, header, "prefix {n}");
            }
            last = b;
        }
    }

    #[test]
    fn limits_refuse_the_header_and_later_decodes() {
        let opts = EncodeOptions {
            sizing: Sizing::Resolution(16),
            ..EncodeOptions::default()
        };
        let (file, _) = encode_mesh(&tetrahedron(), &opts).unwrap();
        let small = Limits {
            max_samples: 10,
            max_memory: u64::MAX,
        };
        let mut s = StreamDecoder::with_limits(small);
        let e = s.push(&file).unwrap_err();
        assert!(matches!(e, Error::TooLarge(_)), "{e}");
        assert!(s.is_empty());
        s.set_limits(Limits::default());
        assert_eq!(s.push(&file).unwrap(), Status::Ready);
        s.set_limits(small);
        assert!(matches!(s.decode(Budget::All, 0), Err(Error::TooLarge(_))));
    }

    #[test]
    fn files_and_callbacks_open_as_slices_do() {
        use crate::source::{ByteSource, CallbackSource, FileSource};
        let opts = EncodeOptions {
            sizing: Sizing::Resolution(24),
            ..EncodeOptions::default()
        };
        let (file, _) = encode_mesh(&tetrahedron(), &opts).unwrap();
        let path = std::env::temp_dir().join(format!("sdv-stream-{}.sdv", std::process::id()));
        let mut cases = vec![
            file.clone(),
            file[..file.len() - 3].to_vec(),
            file[..40].to_vec(),
        ];
        let mut bad = file.clone();
        bad.push(7);
        cases.push(bad);
        let mut crc = file.clone();
        let at = crc.len() - 10;
        crc[at] ^= 1;
        cases.push(crc);
        for bytes in cases {
            std::fs::write(&path, &bytes).unwrap();
            let want = Decoder::open(&bytes).map(|d| d.decode(Budget::All, 0).unwrap());
            let f = FileSource::open(&path).unwrap();
            let unknown =
                CallbackSource::new(None, |o, b: &mut [u8]| bytes.as_slice().read_at(o, b));
            for src in [&f as &dyn ByteSource, &unknown] {
                let got = Decoder::open_source(src, &Limits::default())
                    .map(|d| d.decode(Budget::All, 0).unwrap());
                match (&want, got) {
                    (Ok(x), Ok(y)) => same(x, &y, "source"),
                    (Err(x), Err(y)) => assert_eq!(x.to_string(), y.to_string()),
                    (x, y) => panic!("{:?} vs {:?}", x.is_ok(), y.is_ok()),
                }
            }
        }
        std::fs::remove_file(&path).unwrap();
    }
}
