#include <iostream>

#include "core/class_list.h"
#include "tools/subcommands.h"

namespace bev::tools {

void RegisterClasses(CLI::App& app, Action* action) {
  CLI::App* sub = app.add_subcommand("classes", "Print each dataset's label layers and bits");
  sub->callback([action] {
    *action = [] {
      for (const ClassList& list : {kNuScenesClasses, kArgoverseClasses}) {
        std::cout << list.dataset << ":\n";
        for (int i = 0; i < list.num_classes(); ++i)
          std::cout << "  bit " << i << "  " << list.names[i] << '\n';
        std::cout << "  bit " << list.invalid_bit() << "  INVALID\n";
      }
      return 0;
    };
  });
}

}  // namespace bev::tools
