#!/usr/bin/env bash
# A minimal static OpenCV for the GPU bundle (issue 30), cached in .deps/: the modules srpose
# links (core, imgproc, imgcodecs, features2d, flann, calib3d), PNG and JPEG from Debian's
# static libraries, and nothing that would pull shared libraries onto the lent machine (no
# TIFF, WebP, JPEG 2000, OpenEXR, GDAL, video, GUI, TBB, IPP, OpenCL, ITT, LAPACK).
# The source is PyPI's opencv-python-headless sdist of Debian's OpenCV version (4.6), so the
# bundle decodes, resizes and detects as the default build does.
# Usage: scripts/build_static_opencv.sh   (prints the install prefix on its last line)
set -euo pipefail
cd "$(dirname "$0")/.."

VERSION=4.6.0.66
SHA256=d5291d7e10aa2c19cab6fd86f0d61af8617290ecd2d7ffcb051e446868d04cc5
URL=https://files.pythonhosted.org/packages/fe/5d/f99eb2182c6f7bf9647babe6f86f5e397f6be07a2035bbdf272e7cb16cd4/opencv-python-headless-$VERSION.tar.gz
DEPS=$PWD/.deps
PREFIX=$DEPS/opencv-$VERSION
SDIST=$DEPS/src/opencv-python-headless-$VERSION.tar.gz
LIBDIR=/usr/lib/x86_64-linux-gnu
JOBS=${SRPOSE_JOBS:-$(nproc)}

if [ -f "$PREFIX/.complete" ]; then echo "$PREFIX"; exit 0; fi
for lib in libpng.a libjpeg.a libz.a; do
  [ -f "$LIBDIR/$lib" ] || { echo "build_static_opencv: no $LIBDIR/$lib (apt-get install libpng-dev libjpeg-dev zlib1g-dev)" >&2; exit 1; }
done
mkdir -p "$DEPS/src"
if ! echo "$SHA256  $SDIST" | sha256sum -c --quiet - 2>/dev/null; then
  echo "build_static_opencv: downloading opencv-python-headless $VERSION (95 MB)" >&2
  curl -fsSL -o "$SDIST.tmp" "$URL"
  echo "$SHA256  $SDIST.tmp" | sha256sum -c --quiet - || { echo "build_static_opencv: $URL: wrong sha256" >&2; exit 1; }
  mv "$SDIST.tmp" "$SDIST"
fi
SRC=$DEPS/src/opencv-$VERSION
if [ ! -f "$SRC/CMakeLists.txt" ]; then
  rm -rf "$SRC" "$SRC.tmp" && mkdir -p "$SRC.tmp"
  tar xzf "$SDIST" -C "$SRC.tmp" --strip-components=2 "opencv-python-headless-$VERSION/opencv"
  mv "$SRC.tmp" "$SRC"
fi

OFF=()
for w in TIFF WEBP OPENJPEG JASPER OPENEXR GDAL GDCM IMGCODEC_HDR IMGCODEC_SUNRASTER \
  IMGCODEC_PXM IMGCODEC_PFM FFMPEG GSTREAMER V4L 1394 GTK QT VTK TBB IPP OPENCL ITT LAPACK \
  EIGEN PROTOBUF ADE VA VA_INTEL CUDA OPENMP HALIDE QUIRC ONNX CAROTENE OPENVX; do
  OFF+=("-DWITH_$w=OFF")
done
rm -rf "$DEPS/opencv-build"
cmake -S "$SRC" -B "$DEPS/opencv-build" -G Ninja -DCMAKE_BUILD_TYPE=Release \
  -DCMAKE_INSTALL_PREFIX="$PREFIX" -DBUILD_SHARED_LIBS=OFF -DCMAKE_POSITION_INDEPENDENT_CODE=ON \
  -DBUILD_LIST=core,imgproc,imgcodecs,features2d,flann,calib3d \
  -DBUILD_TESTS=OFF -DBUILD_PERF_TESTS=OFF -DBUILD_EXAMPLES=OFF -DBUILD_DOCS=OFF \
  -DBUILD_opencv_apps=OFF -DBUILD_JAVA=OFF -DBUILD_opencv_python3=OFF -DBUILD_opencv_python2=OFF \
  -DBUILD_PNG=OFF -DBUILD_JPEG=OFF -DBUILD_ZLIB=OFF -DWITH_PNG=ON -DWITH_JPEG=ON \
  -DPNG_LIBRARY="$LIBDIR/libpng.a" -DPNG_PNG_INCLUDE_DIR=/usr/include/libpng16 \
  -DJPEG_LIBRARY="$LIBDIR/libjpeg.a" -DZLIB_LIBRARY="$LIBDIR/libz.a" \
  -DOPENCV_GENERATE_PKGCONFIG=OFF -DCV_TRACE=OFF "${OFF[@]}" >&2
cmake --build "$DEPS/opencv-build" -j "$JOBS" >&2
rm -rf "$PREFIX"
cmake --install "$DEPS/opencv-build" >&2
touch "$PREFIX/.complete"
rm -rf "$DEPS/opencv-build"
echo "$PREFIX"
