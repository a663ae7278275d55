# rosdep rules for Debian 12 (bookworm), to list before the default sources (docs/ros.md, "From an install space"):
#   echo "yaml file://$PWD/rosdep/debian_bookworm.yaml debian" | sudo tee /etc/ros/rosdep/sources.list.d/05-toa-imu-localization.list
#   rosdep update
# libfftw3: rosdistro's base.yaml maps it to [libfftw3-3, libfftw3-dev] on Debian, and bookworm has no libfftw3-3
#           (the library is libfftw3-double3, a dependency of libfftw3-dev).
# mrpt:     base.yaml maps it to libmrpt-dev, every MRPT library (GUI, OpenGL, ...); the package uses four.
libfftw3:
  debian:
    bookworm: [libfftw3-dev]
mrpt:
  debian:
    bookworm: [libmrpt-poses-dev, libmrpt-bayes-dev, libmrpt-math-dev, libmrpt-random-dev]
