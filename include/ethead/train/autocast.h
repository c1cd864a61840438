// bfloat16 autocast on CUDA for a scope, across the LibTorch 1.13 and 2.x
// APIs (a no-op when `on` is false).
#ifndef ETHEAD_TRAIN_AUTOCAST_H_
#define ETHEAD_TRAIN_AUTOCAST_H_

namespace ethead::train {

class Autocast {
 public:
  explicit Autocast(bool on);
  ~Autocast();
  Autocast(const Autocast&) = delete;
  Autocast& operator=(const Autocast&) = delete;

 private:
  bool on_;
};

}  // namespace ethead::train

#endif  // ETHEAD_TRAIN_AUTOCAST_H_
