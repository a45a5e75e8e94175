#define CL_TARGET_OPENCL_VERSION 120
#include "opencl/corner_sampler.hpp"

#include <CL/cl.h>

#include <cstring>

#include "fdml/error.hpp"

namespace fdml::detail {
namespace {

const char* kKernel = R"CLC(
#pragma OPENCL EXTENSION cl_khr_fp64 : enable
#pragma OPENCL FP_CONTRACT OFF
__kernel void corners(__global const double4* edges, const int ne, __global const double* xs,
                      __global const double* ys, __global const double2* offs, __global const double2* dirs,
                      __global const uchar* valid, const int m, __global double* out) {
  const size_t id = get_global_id(0);
  const int k = (int)(id % (size_t)m), j = (int)((id / (size_t)m) % (size_t)m), i = (int)(id / ((size_t)m * m));
  if (i >= m) return;
  if (!valid[i * m + j]) { out[id] = -1.0; return; }
  const double ox = xs[i] + offs[k].x, oy = ys[j] + offs[k].y, ux = dirs[k].x, uy = dirs[k].y;
  // A hit within 1e-9 of an edge's end, or on a nearly parallel edge, is a near-tie that double
  // rounding may decide wrongly: if such a hit could be the first, report NaN (host decides exactly).
  double best = INFINITY, unsure = INFINITY;
  for (int e = 0; e < ne; ++e) {
    const double4 s = edges[e];
    const double ex = s.z - s.x, ey = s.w - s.y, wx = s.x - ox, wy = s.y - oy;
    const double den = ux * ey - uy * ex;
    const double scale = fabs(ux * ey) + fabs(uy * ex);
    if (fabs(den) <= 1e-12 * scale) {
      const double sa = wx * uy - wy * ux, sb = (s.z - ox) * uy - (s.w - oy) * ux;
      const double near = 1e-9 * (fabs(wx) + fabs(wy) + fabs(s.z - ox) + fabs(s.w - oy));
      if (!(sa > near && sb > near) && !(sa < -near && sb < -near)) unsure = 0.0;
      continue;
    }
    const double t = (wx * ey - wy * ex) / den, p = (wx * uy - wy * ux) / den;
    if (p < -1e-9 || p > 1.0 + 1e-9 || t < -1e-9) continue;
    if (p <= 1e-9 || p >= 1.0 - 1e-9 || t <= 1e-9) unsure = fmin(unsure, t);
    else best = fmin(best, t);
  }
  if (unsure <= best * (1.0 + 1e-9) + 1e-12) { out[id] = NAN; return; }
  out[id] = best * sqrt(ux * ux + uy * uy);
}
)CLC";

void check(cl_int err, const char* what) {
  if (err != CL_SUCCESS) throw Error(std::string("OpenCL: ") + what + " failed (error " + std::to_string(err) + ")");
}

}  // namespace

struct OpenClCornerSampler::Impl {
  cl_device_id device = nullptr;
  cl_context context = nullptr;
  cl_command_queue queue = nullptr;
  cl_program program = nullptr;
  cl_kernel kernel = nullptr;
  std::string name;
  ~Impl() {
    if (kernel) clReleaseKernel(kernel);
    if (program) clReleaseProgram(program);
    if (queue) clReleaseCommandQueue(queue);
    if (context) clReleaseContext(context);
  }
};

OpenClCornerSampler::OpenClCornerSampler() : impl_(std::make_unique<Impl>()) {
  cl_uint np = 0;
  if (clGetPlatformIDs(0, nullptr, &np) != CL_SUCCESS || np == 0) throw Error("OpenCL: no platform found");
  std::vector<cl_platform_id> platforms(np);
  clGetPlatformIDs(np, platforms.data(), nullptr);
  // Prefer a GPU with doubles, else any device with doubles.
  for (cl_device_type type : {cl_device_type{CL_DEVICE_TYPE_GPU}, cl_device_type{CL_DEVICE_TYPE_ALL}}) {
    for (cl_platform_id p : platforms) {
      cl_uint nd = 0;
      if (clGetDeviceIDs(p, type, 0, nullptr, &nd) != CL_SUCCESS || nd == 0) continue;
      std::vector<cl_device_id> ds(nd);
      clGetDeviceIDs(p, type, nd, ds.data(), nullptr);
      for (cl_device_id d : ds) {
        cl_device_fp_config fp = 0;
        clGetDeviceInfo(d, CL_DEVICE_DOUBLE_FP_CONFIG, sizeof fp, &fp, nullptr);
        if (fp == 0) continue;
        impl_->device = d;
        break;
      }
      if (impl_->device) break;
    }
    if (impl_->device) break;
  }
  if (!impl_->device) throw Error("OpenCL: no device with double precision");
  char buf[256] = {};
  clGetDeviceInfo(impl_->device, CL_DEVICE_NAME, sizeof buf - 1, buf, nullptr);
  impl_->name = buf;
  cl_int err = CL_SUCCESS;
  impl_->context = clCreateContext(nullptr, 1, &impl_->device, nullptr, nullptr, &err);
  check(err, "clCreateContext");
  impl_->queue = clCreateCommandQueue(impl_->context, impl_->device, 0, &err);
  check(err, "clCreateCommandQueue");
  impl_->program = clCreateProgramWithSource(impl_->context, 1, &kKernel, nullptr, &err);
  check(err, "clCreateProgramWithSource");
  // No -cl-fast-relaxed-math, no -cl-mad-enable: plain IEEE double.
  if (clBuildProgram(impl_->program, 1, &impl_->device, "", nullptr, nullptr) != CL_SUCCESS) {
    char log[4096] = {};
    clGetProgramBuildInfo(impl_->program, impl_->device, CL_PROGRAM_BUILD_LOG, sizeof log - 1, log, nullptr);
    throw Error(std::string("OpenCL: kernel build failed: ") + log);
  }
  impl_->kernel = clCreateKernel(impl_->program, "corners", &err);
  check(err, "clCreateKernel");
}

OpenClCornerSampler::~OpenClCornerSampler() = default;

std::string OpenClCornerSampler::device_name() const { return impl_->name; }

std::vector<double> OpenClCornerSampler::sample(const std::vector<Edge>& edges, const std::vector<double>& xs,
                                                const std::vector<double>& ys, const std::vector<Point2>& offsets,
                                                const std::vector<Point2>& dirs,
                                                const std::vector<unsigned char>& valid) const {
  const int m = static_cast<int>(xs.size());
  const std::size_t total = static_cast<std::size_t>(m) * m * m;
  std::vector<cl_double4> e(edges.size());
  for (std::size_t i = 0; i < edges.size(); ++i) e[i] = {{edges[i].a.x, edges[i].a.y, edges[i].b.x, edges[i].b.y}};
  std::vector<cl_double2> off(offsets.size()), dir(dirs.size());
  for (std::size_t k = 0; k < offsets.size(); ++k) {
    off[k] = {{offsets[k].x, offsets[k].y}};
    dir[k] = {{dirs[k].x, dirs[k].y}};
  }
  cl_int err = CL_SUCCESS;
  auto buffer = [&](const void* data, std::size_t bytes) {
    cl_mem b = clCreateBuffer(impl_->context, CL_MEM_READ_ONLY | CL_MEM_COPY_HOST_PTR, bytes, const_cast<void*>(data), &err);
    check(err, "clCreateBuffer");
    return b;
  };
  cl_mem be = buffer(e.data(), e.size() * sizeof(cl_double4));
  cl_mem bx = buffer(xs.data(), xs.size() * sizeof(double)), by = buffer(ys.data(), ys.size() * sizeof(double));
  cl_mem bo = buffer(off.data(), off.size() * sizeof(cl_double2)), bd = buffer(dir.data(), dir.size() * sizeof(cl_double2));
  cl_mem bv = buffer(valid.data(), valid.size());
  cl_mem out = clCreateBuffer(impl_->context, CL_MEM_WRITE_ONLY, total * sizeof(double), nullptr, &err);
  check(err, "clCreateBuffer");
  const cl_int ne = static_cast<cl_int>(edges.size()), cm = m;
  cl_kernel k = impl_->kernel;
  check(clSetKernelArg(k, 0, sizeof be, &be), "clSetKernelArg");
  check(clSetKernelArg(k, 1, sizeof ne, &ne), "clSetKernelArg");
  check(clSetKernelArg(k, 2, sizeof bx, &bx), "clSetKernelArg");
  check(clSetKernelArg(k, 3, sizeof by, &by), "clSetKernelArg");
  check(clSetKernelArg(k, 4, sizeof bo, &bo), "clSetKernelArg");
  check(clSetKernelArg(k, 5, sizeof bd, &bd), "clSetKernelArg");
  check(clSetKernelArg(k, 6, sizeof bv, &bv), "clSetKernelArg");
  check(clSetKernelArg(k, 7, sizeof cm, &cm), "clSetKernelArg");
  check(clSetKernelArg(k, 8, sizeof out, &out), "clSetKernelArg");
  const std::size_t global = total;
  check(clEnqueueNDRangeKernel(impl_->queue, k, 1, nullptr, &global, nullptr, 0, nullptr, nullptr), "clEnqueueNDRangeKernel");
  std::vector<double> h(total);
  check(clEnqueueReadBuffer(impl_->queue, out, CL_TRUE, 0, total * sizeof(double), h.data(), 0, nullptr, nullptr),
        "clEnqueueReadBuffer");
  for (cl_mem b : {be, bx, by, bo, bd, bv, out}) clReleaseMemObject(b);
  return h;
}

bool opencl_available() {
  try {
    OpenClCornerSampler s;
    return true;
  } catch (const Error&) {
    return false;
  }
}

}  // namespace fdml::detail
