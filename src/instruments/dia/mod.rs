//! DIA (digital image analysis): the 2D-to-3D volume fraction conversion. Work in progress.
