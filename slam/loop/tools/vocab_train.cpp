// vocab_train: trains the ORB bag-of-words vocabulary of loop closure from dataset images.
//
//   vocab_train --out FILE [--k K] [--levels L] [--every N] [--max-images N] [--seed S]
//               DATASET_DIR...
//
// Takes every N-th colour image (default 30) of each dataset folder (TUM layout or EuRoC, as
// slam::io reads them), extracts ORB with the options OMFF-SLAM uses (features::OrbOptions'
// defaults: 1000 features, 8 levels, 1.2), trains a tree of branching K (default 10) and depth
// L (default 5) and writes it. --max-images caps the images taken per dataset (default: no cap).
// Exit codes: 0 ok, 1 input or training error, 2 usage error.

#include <chrono>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "slam/features/gray_image.hpp"
#include "slam/features/orb.hpp"
#include "slam/io/dataset.hpp"
#include "slam/io/images.hpp"
#include "slam/io/sensor_files.hpp"
#include "slam/loop/vocabulary.hpp"

namespace {

constexpr const char* kUsage =
    "usage: vocab_train --out FILE [--k K] [--levels L] [--every N] [--max-images N] [--seed S]\n"
    "                   DATASET_DIR...\n";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Args {
  std::filesystem::path out;
  slam::loop::VocabularyTrainingOptions training;
  int every = 30;
  int max_images = 0;  // per dataset; 0 = no cap
  std::vector<std::filesystem::path> datasets;
};

int parse_int(std::string_view name, const char* value, int min) {
  std::size_t used = 0;
  int v = 0;
  try {
    v = std::stoi(value, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || value[used] != '\0' || v < min) {
    throw UsageError(std::string(name) + " wants an integer >= " + std::to_string(min) + ", got '" + value + "'");
  }
  return v;
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string_view arg = argv[i];
    auto value = [&]() -> const char* {
      if (i + 1 >= argc) throw UsageError(std::string(arg) + " needs a value");
      return argv[++i];
    };
    if (arg == "--out") {
      a.out = value();
    } else if (arg == "--k") {
      a.training.branching = parse_int(arg, value(), 2);
    } else if (arg == "--levels") {
      a.training.levels = parse_int(arg, value(), 1);
    } else if (arg == "--every") {
      a.every = parse_int(arg, value(), 1);
    } else if (arg == "--max-images") {
      a.max_images = parse_int(arg, value(), 1);
    } else if (arg == "--seed") {
      a.training.seed = static_cast<std::uint32_t>(parse_int(arg, value(), 0));
    } else if (arg == "-h" || arg == "--help") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (arg.starts_with("-")) {
      throw UsageError("unknown option " + std::string(arg));
    } else {
      a.datasets.emplace_back(arg);
    }
  }
  if (a.out.empty()) throw UsageError("--out is required");
  if (a.datasets.empty()) throw UsageError("no dataset folder given");
  return a;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  try {
    args = parse(argc, argv);
  } catch (const UsageError& e) {
    std::fprintf(stderr, "vocab_train: %s\n%s", e.what(), kUsage);
    return 2;
  }
  try {
    const auto t0 = std::chrono::steady_clock::now();
    slam::features::OrbExtractor orb{slam::features::OrbOptions{}};
    slam::features::GrayImage gray;
    slam::features::OrbFeatures features;
    std::vector<std::vector<slam::loop::Descriptor>> images;
    std::size_t descriptors = 0;
    for (const auto& dir : args.datasets) {
      const slam::io::DatasetFiles files = slam::io::find_dataset_files(dir);
      if (!files.color_index) throw std::runtime_error(dir.string() + ": no colour images");
      slam::io::ImageListOptions lo;
      lo.unit = files.unit;
      slam::io::ImageListReader reader(*files.color_index, files.color_dir, lo);
      int index = 0;
      int taken = 0;
      while (auto entry = reader.next()) {
        if (index++ % args.every != 0) continue;
        if (args.max_images > 0 && taken >= args.max_images) break;
        slam::features::to_gray(slam::io::read_color_image(entry->file), &gray);
        orb.extract(gray, &features);
        descriptors += features.descriptors.size();
        images.push_back(features.descriptors);
        ++taken;
      }
      std::fprintf(stderr, "vocab_train: %s: %d images\n", dir.string().c_str(), taken);
    }
    const double extract_s = seconds_since(t0);
    std::fprintf(stderr, "vocab_train: %zu images, %zu descriptors, ORB in %.1f s\n", images.size(), descriptors,
                 extract_s);
    const auto t1 = std::chrono::steady_clock::now();
    const slam::loop::Vocabulary vocabulary = slam::loop::Vocabulary::train(images, args.training);
    const double train_s = seconds_since(t1);
    vocabulary.save(args.out);
    std::printf("vocab_train: k %d, L %d, %zu words, %zu nodes from %zu images (%zu descriptors); ORB %.1f s, "
                "training %.1f s; wrote %s (%ju bytes)\n",
                vocabulary.branching(), vocabulary.levels(), vocabulary.size(), vocabulary.node_count(),
                images.size(), descriptors, extract_s, train_s, args.out.string().c_str(),
                static_cast<std::uintmax_t>(std::filesystem::file_size(args.out)));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "vocab_train: %s\n", e.what());
    return 1;
  }
  return 0;
}
