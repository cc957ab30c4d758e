// The renderer module libgrain_render.so (reports/render_plugin.h): OSMesa off-screen
// rendering and OpenCV's PNG and MP4 writers, behind RenderPluginApi.
#define GL_GLEXT_PROTOTYPES
#include <algorithm>
#include <cmath>
#include <memory>

#include <GL/gl.h>
#include <GL/glext.h>
#include <GL/osmesa.h>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "common/error.h"
#include "reports/camera.h"
#include "reports/render_plugin.h"

namespace grain {
namespace {

using camera::Frame;
using camera::Window;

const char* kVertex = R"(#version 120
uniform float size;
void main() {
  gl_Position = gl_ModelViewProjectionMatrix * gl_Vertex;
  gl_PointSize = size;
})";

// A sphere impostor: discard outside the disc, Lambert + ambient shading from the sphere's
// normal, and the depth of the sphere's surface rather than of its centre.
const char* kFragment = R"(#version 120
uniform vec3 color;
uniform float depth_radius;
void main() {
  vec2 c = gl_PointCoord * 2.0 - 1.0;
  float r2 = dot(c, c);
  if (r2 > 1.0) discard;
  float z = sqrt(1.0 - r2);
  vec3 n = vec3(c.x, -c.y, z);
  float light = 0.3 + 0.7 * max(dot(n, normalize(vec3(-0.4, 0.6, 0.7))), 0.0);
  gl_FragColor = vec4(color * light, 1.0);
  gl_FragDepth = gl_FragCoord.z - z * depth_radius;
})";

GLuint Compile(GLenum type, const char* source) {
  const GLuint shader = glCreateShader(type);
  glShaderSource(shader, 1, &source, nullptr);
  glCompileShader(shader);
  GLint ok = 0;
  glGetShaderiv(shader, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[1024];
    glGetShaderInfoLog(shader, sizeof(log), nullptr, log);
    throw UserError(std::string("OSMesa could not compile the particle shader: ") + log);
  }
  return shader;
}

// The off-screen context, released (and no longer current) however Render leaves.
class Context {
 public:
  Context(int width, int height) : buffer_(static_cast<size_t>(width) * height * 4) {
    context_ = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
    if (context_ == nullptr) throw UserError("OSMesa could not create an off-screen OpenGL context");
    if (!OSMesaMakeCurrent(context_, buffer_.data(), GL_UNSIGNED_BYTE, width, height)) {
      OSMesaDestroyContext(context_);
      throw UserError("OSMesa could not make its context current");
    }
  }
  ~Context() {
    OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0);
    OSMesaDestroyContext(context_);
  }
  Context(const Context&) = delete;
  Context& operator=(const Context&) = delete;
  const std::vector<uint8_t>& buffer() const { return buffer_; }

 private:
  std::vector<uint8_t> buffer_;
  OSMesaContext context_;
};

// One OpenGL pass in order: context, camera, shaders, the clouds, the container's edges,
// the read-back. It stays one function (over 80 lines) because every step works on the GL
// state the one before it set; split, each piece would depend on hidden state.
Image RenderGl(const std::vector<Cloud>& clouds, View view, const RenderOptions& options) {
  const Context context(options.width, options.height);
  const std::vector<uint8_t>& buffer = context.buffer();
  const Window w = Frame(view, options);
  glViewport(0, 0, options.width, options.height);
  glClearColor(1, 1, 1, 1);
  glClearDepth(1);
  glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
  glEnable(GL_DEPTH_TEST);
  glMatrixMode(GL_PROJECTION);
  glLoadIdentity();
  glOrtho(w.u0, w.u1, w.v0, w.v1, w.near, w.far);
  glMatrixMode(GL_MODELVIEW);
  // World to eye: the rows of Eye().
  const GLdouble front[16] = {0, 0, -1, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 1};  // column-major
  const GLdouble top[16] = {0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  glLoadMatrixd(view == View::kFront ? front : top);

  // The container's edges.
  if (options.container.minCoeff() > 0) {
    const Eigen::Vector3d& s = options.container;
    glColor3f(0.35f, 0.35f, 0.35f);
    glLineWidth(1.5f);
    glBegin(GL_LINES);
    for (int axis = 0; axis < 3; ++axis) {
      for (int corner = 0; corner < 4; ++corner) {
        Eigen::Vector3d a = Eigen::Vector3d::Zero();
        const int u = (axis + 1) % 3, v = (axis + 2) % 3;
        a(u) = (corner & 1) ? s(u) : 0;
        a(v) = (corner & 2) ? s(v) : 0;
        Eigen::Vector3d b = a;
        b(axis) = s(axis);
        glVertex3d(a.x(), a.y(), a.z());
        glVertex3d(b.x(), b.y(), b.z());
      }
    }
    glEnd();
  }

  // The particles as sphere impostors.
  const GLuint vertex = Compile(GL_VERTEX_SHADER, kVertex);
  const GLuint fragment = Compile(GL_FRAGMENT_SHADER, kFragment);
  const GLuint program = glCreateProgram();
  glAttachShader(program, vertex);
  glAttachShader(program, fragment);
  glLinkProgram(program);
  glDeleteShader(vertex);  // freed with the program
  glDeleteShader(fragment);
  GLint linked = 0;
  glGetProgramiv(program, GL_LINK_STATUS, &linked);
  if (!linked) {
    glDeleteProgram(program);
    throw UserError("OSMesa could not link the particle shaders");
  }
  glUseProgram(program);
  const double pixels_per_metre = options.width / (w.u1 - w.u0);
  glUniform1f(glGetUniformLocation(program, "size"), static_cast<float>(2 * options.radius * pixels_per_metre));
  // The sphere's radius in window depth units (glOrtho maps far - near to 1).
  glUniform1f(glGetUniformLocation(program, "depth_radius"), static_cast<float>(options.radius / (w.far - w.near)));
  glEnable(GL_VERTEX_PROGRAM_POINT_SIZE);
  glEnable(GL_POINT_SPRITE);
  glEnableClientState(GL_VERTEX_ARRAY);
  for (const Cloud& cloud : clouds) {
    glUniform3f(glGetUniformLocation(program, "color"), cloud.color[0], cloud.color[1], cloud.color[2]);
    glVertexPointer(3, GL_DOUBLE, 0, cloud.points->data());
    glDrawArrays(GL_POINTS, 0, static_cast<GLsizei>(cloud.points->rows()));
  }
  glFinish();
  glDeleteProgram(program);

  Image image;
  image.width = options.width;
  image.height = options.height;
  image.rgb.resize(static_cast<size_t>(options.width) * options.height * 3);
  for (int row = 0; row < options.height; ++row) {
    const uint8_t* source = buffer.data() + 4 * static_cast<size_t>(options.height - 1 - row) * options.width;
    for (int column = 0; column < options.width; ++column) {
      std::copy(source + 4 * column, source + 4 * column + 3,
                image.rgb.data() + 3 * (static_cast<size_t>(row) * options.width + column));
    }
  }
  return image;
}

void WritePngCv(const std::string& path, const Image& image) {
  cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  bool written = false;
  try {
    written = cv::imwrite(path, bgr);
  } catch (const cv::Exception& e) {
    throw UserError(path + ": cannot write the image (" + e.err + "; give a .png file)");
  }
  if (!written) throw UserError(path + ": cannot write the PNG");
}

cv::Mat Bgr(const Image& image) {
  cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<uint8_t*>(image.rgb.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return bgr;
}

void* OpenVideo(const std::string& path, int width, int height, double fps) {
  // H.264 ("avc1"), which browsers play; MPEG-4 Part 2 ("mp4v") only when OpenCV's FFmpeg
  // has no H.264 encoder.
  const cv::Size size(width, height);
  auto writer = std::make_unique<cv::VideoWriter>(path, cv::VideoWriter::fourcc('a', 'v', 'c', '1'), fps, size);
  if (!writer->isOpened()) writer->open(path, cv::VideoWriter::fourcc('m', 'p', '4', 'v'), fps, size);
  return writer->isOpened() ? writer.release() : nullptr;
}

void WriteVideoFrame(void* video, const Image& image) { static_cast<cv::VideoWriter*>(video)->write(Bgr(image)); }

void CloseVideo(void* video) { delete static_cast<cv::VideoWriter*>(video); }

int CountVideoFrames(const std::string& path) {
  cv::VideoCapture capture(path, cv::CAP_FFMPEG);  // the writer's own backend (GStreamer would print on a bad file)
  if (!capture.isOpened()) return -1;
  int frames = 0;
  for (cv::Mat frame; capture.read(frame) && !frame.empty();) ++frames;
  return frames;
}

bool ImageSize(const std::string& path, int* width, int* height) {
  const cv::Mat image = cv::imread(path, cv::IMREAD_COLOR);
  if (image.empty()) return false;
  *width = image.cols;
  *height = image.rows;
  return true;
}

}  // namespace
}  // namespace grain

extern "C" const grain::RenderPluginApi* grain_render_plugin() {
  static const grain::RenderPluginApi api = [] {
    grain::RenderPluginApi a;
    a.render = grain::RenderGl;
    a.write_png = grain::WritePngCv;
    a.open_video = grain::OpenVideo;
    a.write_video_frame = grain::WriteVideoFrame;
    a.close_video = grain::CloseVideo;
    a.count_video_frames = grain::CountVideoFrames;
    a.image_size = grain::ImageSize;
    return a;
  }();
  return &api;
}
