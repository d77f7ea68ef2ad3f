//! File boundaries: atomic writes ([`atomic`]), delimited tables ([`table`]),
//! NumPy arrays ([`npy`]), instrument definition lookup ([`lookup`]), the
//! HDF5 ground truth ([`truth`]) and its XDMF sidecar ([`xdmf`]).

pub mod atomic;
pub mod checkpoint;
pub mod lookup;
pub mod npy;
pub mod table;
pub mod truth;
pub mod xdmf;
