#pragma once

// The silhouette renderers by name, for the command-line tools and the daemon: "cpu" (the CPU
// rasterizer, core/raster/cpu_rasterizer.h) and "osmesa" (render/osmesa_renderer.h), each with
// its default options.

#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "core/raster/silhouette_renderer.h"

namespace scape {

// OK when `name` is one of the renderers' names, "cpu" or "osmesa"; else InvalidArgument
// "<field>: expected cpu or osmesa, got \"<name>\"" (`field`: what the caller calls the setting,
// e.g. a flag). Creates nothing, for checking options before anything is built.
absl::Status CheckRendererName(const std::string& name, const std::string& field = "renderer");

// A new renderer of kind `name`, "cpu" or "osmesa". CheckRendererName's error for another name;
// the renderer's own error when it cannot be created.
absl::StatusOr<std::shared_ptr<SilhouetteRenderer>> MakeRenderer(
    const std::string& name, const std::string& field = "renderer");

}  // namespace scape
