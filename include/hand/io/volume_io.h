#pragma once
#include <Eigen/Core>
#include <string>

#include "hand/io/volume.h"

namespace hand::io {

/// Options for formats that carry no geometry (2D slice stacks).
struct VolumeReadOptions {
  Eigen::Vector3d stack_spacing{1, 1, 1};  ///< mm: in-plane x, y and slice distance
  Eigen::Vector3d stack_origin{0, 0, 0};   ///< mm: world position of the first voxel
};

/// Reads a volume, the format chosen by extension:
///   .nii .nii.gz   NIfTI-1 (reference nifti1_io); world from the sform when its code > 0,
///                  else the qform, else pixdim only
///   .mha .mhd      MetaImage (LPS on disk, converted to RAS)
///   .vti           VTK XML image data (origin, spacing, direction)
///   .nrrd .nhdr    NRRD (space directions and origin honoured; LPS converted to RAS)
///   a folder or .tif/.tiff/.png  2D slices (sorted by name) through OpenImageIO, geometry
///                  from `options`; a single multi-page TIFF is a stack too
///                  Slices: pixel (column c, row r) of slice s is voxel (i, j, k) = (c, r, s);
///                  row 0 is the top row, so j grows downwards in the picture; direction is the
///                  identity. Names sort naturally (slice2 before slice10). All slices must have
///                  the same size. Integer pixels keep their values (16-bit stays 0..65535);
///                  colour becomes Rec. 709 luminance (then VoxelKind::Intensity); alpha is
///                  ignored.
/// Integer data types give VoxelKind::Label, floating types VoxelKind::Intensity (so an
/// integer-typed MRI scan reads as Label; NIfTI integers scaled to non-integers: Intensity).
/// Throws hand::Error naming the file and the problem (missing, empty, truncated, bad
/// magic, unsupported type). NaN voxels are read as they are; stages that cannot use them
/// reject them.
Volume read_volume(const std::string& path, const VolumeReadOptions& options = {});

/// Writes .nii/.nii.gz (sform and qform both set to the same affine, codes "scanner"),
/// .mha/.mhd or .vti, through a staged temporary file. Labels are written as the smallest
/// integer type that holds them, intensities as float32. Throws hand::Error.
void write_volume(const std::string& path, const Volume& volume);

/// True when the path's extension is one read_volume understands (folders not included).
bool is_volume_path(const std::string& path);

}  // namespace hand::io
