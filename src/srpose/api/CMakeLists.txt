# The public C++ API (srpose/srpose.h): PoseEstimator over the detector and the model.
srpose_library(srpose_api DEPS srpose_model srpose_features srpose_viz HEADERS srpose/srpose.h)
