// Everything a plugin needs: include this one header.
#pragma once

#include <vita/abi.hpp>
#include <vita/contract.hpp>
#include <vita/message.hpp>
#include <vita/messages.hpp>
#include <vita/node.hpp>
#include <vita/plugin.hpp>
#include <vita/tree_leaf.hpp>

#include <spdlog/spdlog.h>
