//! File boundaries: atomic writes ([`atomic`]), delimited tables
//! ([`table`]), fast text for big tables ([`text`]) and a fast reader of
//! big numeric ones ([`fastnum`]), NumPy arrays
//! ([`npy`]), bulk outputs whose format the extension chooses ([`bulk`]),
//! image stacks as `.npy` / HDF5 ([`images`]),
//! instrument definition lookup ([`lookup`]), the HDF5 ground truth
//! ([`truth`]) and its XDMF sidecar ([`xdmf`]).

pub mod atomic;
pub mod bulk;
pub mod checkpoint;
pub mod fastnum;
pub mod images;
pub mod lookup;
pub mod npy;
pub mod table;
pub mod text;
pub mod truth;
pub mod xdmf;
