#include "render/renderer_factory.h"

#include "absl/strings/str_cat.h"
#include "core/raster/cpu_rasterizer.h"
#include "core/util/status_macros.h"
#include "render/osmesa_renderer.h"

namespace scape {

absl::Status CheckRendererName(const std::string& name, const std::string& field) {
  if (name == "cpu" || name == "osmesa") return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat(field, ": expected cpu or osmesa, got \"", name, "\""));
}

absl::StatusOr<std::shared_ptr<SilhouetteRenderer>> MakeRenderer(const std::string& name,
                                                                 const std::string& field) {
  SCAPE_RETURN_IF_ERROR(CheckRendererName(name, field));
  if (name == "cpu") {
    SCAPE_ASSIGN_OR_RETURN(auto r, CpuRasterizer::Create());
    return std::shared_ptr<SilhouetteRenderer>(std::move(r));
  }
  SCAPE_ASSIGN_OR_RETURN(auto r, OsmesaRenderer::Create());
  return std::shared_ptr<SilhouetteRenderer>(std::move(r));
}

}  // namespace scape
