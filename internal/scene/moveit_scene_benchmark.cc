// Parse time of MotionBenchMaker's scene and request files (../shared/benchmarks, see its README):
//   build/bin/moveit_scene_benchmark [--benchmark_filter=...]
// One benchmark per family, each iteration parsing the text (already in memory) of problem 1 of
// that family; LoadFile also reads the file.
#include <benchmark/benchmark.h>
#include <yaml-cpp/yaml.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include "absl/strings/str_cat.h"
#include "internal/common/file.h"
#include "internal/scene/moveit_scene.h"

namespace vrc::scene {
namespace {

const std::string kMbmDir =
    std::string(VRC_SOURCE_DIR) + "/../shared/benchmarks/motionbenchmaker/panda";

std::string Text(benchmark::State& state, const std::string& path) {
  absl::StatusOr<std::string> text = ReadTextFile(path, "problem");
  if (!text.ok()) {
    state.SkipWithError(std::string(text.status().message()).c_str());
    return "";
  }
  return *text;
}

// Parses `file` of `family` with `parse` (ParseMoveItScene or ParseMoveItRequest).
template <typename Parse>
void ParseLoop(benchmark::State& state, const char* family, const char* file, Parse parse) {
  const std::string path = absl::StrCat(kMbmDir, "/", family, "/", file);
  const std::string text = Text(state, path);
  for (auto _ : state) {
    auto parsed = parse(text, path);
    if (!parsed.ok()) state.SkipWithError(std::string(parsed.status().message()).c_str());
    benchmark::DoNotOptimize(parsed);
  }
}

void BM_ParseScene(benchmark::State& state, const char* family) {
  ParseLoop(state, family, "scene0001.yaml", ParseMoveItScene);
}

// yaml-cpp's YAML::Load alone: the floor under BM_ParseScene.
void BM_YamlLoadScene(benchmark::State& state, const char* family) {
  const std::string text = Text(state, absl::StrCat(kMbmDir, "/", family, "/scene0001.yaml"));
  for (auto _ : state) {
    YAML::Node root = YAML::Load(text);
    benchmark::DoNotOptimize(root);
  }
}

void BM_ParseRequest(benchmark::State& state, const char* family) {
  ParseLoop(state, family, "request0001.yaml", ParseMoveItRequest);
}

void BM_LoadSceneAndRequestFile(benchmark::State& state, const char* family) {
  const std::string dir = absl::StrCat(kMbmDir, "/", family, "/");
  for (auto _ : state) {
    absl::StatusOr<MoveItScene> scene = LoadMoveItSceneFile(dir + "scene0001.yaml");
    absl::StatusOr<MoveItRequest> request = LoadMoveItRequestFile(dir + "request0001.yaml");
    if (!scene.ok() || !request.ok()) state.SkipWithError("problem 1 does not load");
    benchmark::DoNotOptimize(scene);
    benchmark::DoNotOptimize(request);
  }
}

#define VRC_FAMILY_BENCHMARKS(family)                   \
  BENCHMARK_CAPTURE(BM_ParseScene, family, #family);    \
  BENCHMARK_CAPTURE(BM_YamlLoadScene, family, #family); \
  BENCHMARK_CAPTURE(BM_ParseRequest, family, #family);  \
  BENCHMARK_CAPTURE(BM_LoadSceneAndRequestFile, family, #family)

VRC_FAMILY_BENCHMARKS(bookshelf_small);
VRC_FAMILY_BENCHMARKS(bookshelf_tall);
VRC_FAMILY_BENCHMARKS(bookshelf_thin);
VRC_FAMILY_BENCHMARKS(box);
VRC_FAMILY_BENCHMARKS(table_pick);

}  // namespace
}  // namespace vrc::scene

BENCHMARK_MAIN();
