//! libjpeg's whole-image coefficient arrays, held in a buffer that is
//! reused from one image to the next.
//!
//! `jpeg_read_coefficients` asks libjpeg's memory manager for one array of
//! blocks per component (`request_virt_barray`), has them allocated
//! (`realize_virt_arrays`) and reaches them row by row
//! (`access_virt_barray`). Its own manager mallocs the arrays for every
//! image (a few MB the system must map and zero each time, on every core:
//! more time than the inverse DCT); [`Arrays::install`] replaces those
//! three methods so that the arrays live in a [`BlockStore`] that a batch
//! of files reuses. Each array's rows are zeroed when first reached, as
//! libjpeg's are (its decoders only write the nonzero coefficients), so the
//! zeroing happens just before the decoder fills them.
//!
//! For a file of one scan, whose rows the decoder fills once, in order, the
//! arrays can be rings ([`Arrays::set_rings`]): each keeps only its last
//! rows, which a caller transforms as they are completed (see
//! `jpeg::from_coefficients`). The coefficients then never leave the cache,
//! instead of a few MB of them being written and read back per image.

use std::os::raw::{c_int, c_void};

use mozjpeg_sys::{
    boolean, jpeg_common_struct, jpeg_decompress_struct, jvirt_barray_control, JBLOCK, JBLOCKARRAY, JBLOCKROW,
    JDIMENSION,
};

/// The blocks of the images one thread decodes; kept as long as the store.
#[derive(Default)]
pub struct BlockStore {
    blocks: Vec<JBLOCK>,
}

impl BlockStore {
    /// The blocks held (for the tests: a ring's few rows, or whole images').
    #[cfg(test)]
    pub fn held_blocks(&self) -> usize {
        self.blocks.len()
    }
}

/// The arrays of one decode, reached from libjpeg through `client_data`.
pub struct Arrays<'a> {
    store: &'a mut BlockStore,
    /// Per array: blocks per row and rows, as requested.
    shapes: Vec<(usize, usize)>,
    /// Per array, once realized: the index of its first row in `rows`.
    first_row: Vec<usize>,
    /// Per array: how many of its rows are zeroed (from the first).
    zeroed: Vec<usize>,
    /// Per array: the most rows one access reaches, as requested.
    max_access: Vec<usize>,
    /// Whether the arrays are rings of [`RING_ACCESSES`] accesses' rows.
    rings: bool,
    /// Every row of every array.
    rows: Vec<JBLOCKROW>,
    /// libjpeg's own `realize_virt_arrays` (for any sample arrays).
    realize_others: Option<unsafe extern "C-unwind" fn(&mut jpeg_common_struct)>,
}

impl<'a> Arrays<'a> {
    /// Arrays to be held in `store`.
    pub fn new(store: &'a mut BlockStore) -> Arrays<'a> {
        Arrays {
            store,
            shapes: Vec::new(),
            first_row: Vec::new(),
            zeroed: Vec::new(),
            max_access: Vec::new(),
            rings: false,
            rows: Vec::new(),
            realize_others: None,
        }
    }

    /// Holds each array as a ring of its last rows: for a decode that
    /// reaches every row once, in order (a file of one scan), whose rows
    /// are read back before the decoder moves [`RING_ACCESSES`] accesses
    /// on. Before [`Arrays::install`].
    pub fn set_rings(&mut self, rings: bool) {
        self.rings = rings;
    }

    /// Makes `cinfo`'s memory manager keep its block arrays here.
    ///
    /// # Safety
    ///
    /// `cinfo` is created (it has its memory manager) and has not
    /// requested arrays yet; `self` stays in place and alive for as long as
    /// `cinfo` is used.
    pub unsafe fn install(&mut self, cinfo: &mut jpeg_decompress_struct) {
        cinfo.common.client_data = self as *mut Arrays as *mut c_void;
        let mem = &mut *cinfo.common.mem;
        self.realize_others = mem.realize_virt_arrays;
        mem.request_virt_barray = Some(request);
        mem.realize_virt_arrays = Some(realize);
        mem.access_virt_barray = Some(access);
    }
}

/// The arrays of the decode `cinfo` belongs to.
///
/// # Safety
///
/// `cinfo.client_data` was set by [`Arrays::install`].
unsafe fn arrays(cinfo: &mut jpeg_common_struct) -> &mut Arrays<'_> {
    &mut *(cinfo.client_data as *mut Arrays)
}

/// A failure inside the memory manager: unwinds like libjpeg's own errors
/// (see `jpeg::fail`).
fn fail() -> ! {
    std::panic::resume_unwind(Box::new("coefficient array error"))
}

/// How many accesses' rows a ring holds: the rows being filled and those
/// completed before them, not yet read back.
pub const RING_ACCESSES: usize = 2;

/// The handle of the `k`-th array requested (libjpeg's coefficient
/// controller requests one per component, in order).
pub fn handle(k: usize) -> *mut jvirt_barray_control {
    (k + 1) as *mut jvirt_barray_control
}

/// libjpeg's `request_virt_barray`: the handle of array `k` is `k + 1`.
unsafe extern "C-unwind" fn request(
    cinfo: &mut jpeg_common_struct,
    _pool: c_int,
    _pre_zero: boolean,
    blocks_per_row: JDIMENSION,
    rows: JDIMENSION,
    max_access: JDIMENSION,
) -> *mut jvirt_barray_control {
    let a = arrays(cinfo);
    a.shapes.push((blocks_per_row as usize, rows as usize));
    a.max_access.push((max_access as usize).max(1));
    handle(a.shapes.len() - 1)
}

/// libjpeg's `realize_virt_arrays`: all arrays in the store (zeroed by
/// [`access`]).
unsafe extern "C-unwind" fn realize(cinfo: &mut jpeg_common_struct) {
    if let Some(others) = arrays(cinfo).realize_others {
        others(cinfo);
    }
    let a = arrays(cinfo);
    // Per array, the rows held: all, or a ring's.
    let held: Vec<usize> = a
        .shapes
        .iter()
        .zip(&a.max_access)
        .map(|(&(_, h), &m)| if a.rings { h.min(RING_ACCESSES.saturating_mul(m)) } else { h })
        .collect();
    let total = a.shapes.iter().zip(&held).try_fold(0usize, |n, (&(w, _), &k)| n.checked_add(w.checked_mul(k)?));
    let Some(total) = total else { fail() };
    if a.store.blocks.len() < total {
        a.store.blocks.resize(total, [0; 64]);
    }
    let base = a.store.blocks.as_mut_ptr();
    let (mut offset, mut rows, mut first_row) = (0, Vec::new(), Vec::new());
    for (&(w, h), &k) in a.shapes.iter().zip(&held) {
        first_row.push(rows.len());
        // SAFETY: offset + (r % k) * w < total (the blocks just allocated).
        rows.extend((0..h).map(|r| unsafe { base.add(offset + (r % k.max(1)) * w) }));
        offset += w * k;
    }
    a.zeroed = vec![0; a.shapes.len()];
    (a.rows, a.first_row) = (rows, first_row);
}

/// libjpeg's `access_virt_barray`: rows `start..start + n` of an array
/// (every row is in memory; rows not reached before are zeroed first).
unsafe extern "C-unwind" fn access(
    cinfo: &mut jpeg_common_struct,
    handle: *mut jvirt_barray_control,
    start: JDIMENSION,
    n: JDIMENSION,
    _writable: boolean,
) -> JBLOCKARRAY {
    let a = arrays(cinfo);
    let k = (handle as usize).wrapping_sub(1);
    let (Some(&(w, h)), Some(&first), Some(zeroed)) = (a.shapes.get(k), a.first_row.get(k), a.zeroed.get_mut(k)) else {
        fail()
    };
    let end = (start as usize).saturating_add(n as usize);
    if end > h {
        fail();
    }
    if a.rings {
        // A ring holds what one decode of one scan reaches: rows in order,
        // the last RING_ACCESSES accesses' (see `Arrays::set_rings`).
        let m = a.max_access.get(k).copied().unwrap_or(1);
        if n as usize > m || (start as usize).saturating_add(RING_ACCESSES * m) < *zeroed {
            fail();
        }
        for r in *zeroed..end.max(*zeroed) {
            // SAFETY: row r of this array is w blocks of the store (`realize`).
            std::ptr::write_bytes(a.rows[first + r], 0, w);
        }
        *zeroed = end.max(*zeroed);
    } else if end > *zeroed {
        // SAFETY: rows zeroed..end of this array are contiguous blocks of
        // the store (see `realize`); all-zero bytes are a valid block.
        std::ptr::write_bytes(a.rows[first + *zeroed], 0, (end - *zeroed) * w);
        *zeroed = end;
    }
    a.rows.as_mut_ptr().add(first + start as usize)
}
